"""The simulated participants are reproducible and answer what the store accepts.

Profiles are a pure function of (seed, index); a driver with the same seed acts the same on the
same observations; survey answers pass the store's own checks for the paper's question lists.
"""

from __future__ import annotations

import numpy as np

from interpretrt.store import protocol as rules
from interpretrt.store_api import protocol_schemas as p
from interpretrt.study_simulation.driver import LaypersonDriver, record_demonstration
from interpretrt.study_simulation.instructions import POOL
from interpretrt.study_simulation.profiles import make_profile, make_profiles
from interpretrt.study_simulation.questionnaire import (
    Experience,
    background_answers,
    post_study_answers,
)


def test_profiles_are_a_pure_function_of_seed_and_index() -> None:
    assert make_profiles(6, seed=3) == make_profiles(6, seed=3)
    assert make_profiles(8, seed=3)[:4] == make_profiles(4, seed=3)
    assert make_profiles(6, seed=3) != make_profiles(6, seed=4)
    assert make_profile(2, seed=3, quick=True) == make_profile(2, seed=3, quick=True)


def test_profiles_vary_and_stay_within_the_plan() -> None:
    profiles = make_profiles(34, seed=0)
    assert len({profile.label for profile in profiles}) == 34
    assert len({profile.archetype for profile in profiles}) >= 4
    assert len({round(profile.skill.max_speed, 3) for profile in profiles}) == 34
    for profile in profiles:
        plan = profile.plan
        assert 2 <= plan.trials <= 4
        assert len(plan.demos_per_trial) == plan.trials == len(plan.instructions_per_trial)
        assert all(count >= 1 for count in plan.demos_per_trial)
        assert sum(plan.instructions_per_trial) <= len(profile.instructions)
        assert set(profile.instructions) <= set(POOL)
        assert len(set(profile.instructions)) == len(profile.instructions)
        assert not profile.declines
    quick = make_profiles(34, seed=0, quick=True)
    assert all(1 <= profile.plan.trials <= 2 for profile in quick)


def test_decliners_come_after_the_participants() -> None:
    profiles = make_profiles(4, seed=1, decliners=2)
    assert [profile.declines for profile in profiles] == [False] * 4 + [True] * 2
    assert profiles[4].label.startswith("D05")


def test_a_driver_with_the_same_seed_acts_the_same() -> None:
    skill = make_profiles(3, seed=5)[2].skill
    rng = np.random.default_rng(0)
    observations = [(rng.uniform(-1, 1, (8, 7)).astype(np.float32),
                     rng.uniform(0, 1, 7).astype(np.float32)) for _ in range(60)]

    def actions(seed: int) -> np.ndarray:
        driver = LaypersonDriver(skill)
        driver.reset(seed)
        return np.stack([driver.act(tiles, indicators) for tiles, indicators in observations])

    assert np.array_equal(actions(7), actions(7))
    assert not np.array_equal(actions(7), actions(8))


def test_a_recorded_demonstration_is_reproducible() -> None:
    skill = make_profiles(1, seed=2)[0].skill
    first = record_demonstration(skill, 0, seed=11, max_steps=80)
    again = record_demonstration(skill, 0, seed=11, max_steps=80)
    assert len(first) == 80
    assert np.array_equal(first.actions, again.actions)
    stretch = record_demonstration(skill, 0, seed=11, stop_after=30)
    assert len(stretch) == 30


def test_practice_makes_the_driver_steadier_up_to_a_floor() -> None:
    skill = make_profiles(1, seed=0)[0].skill
    later = skill
    for _ in range(50):
        later = later.practised()
    assert skill.steer_noise > later.steer_noise >= 0.01
    assert skill.max_speed <= later.max_speed <= 1.0


def _questions(items: list[p.SurveyQuestion]) -> list[dict[str, object]]:
    return [item.model_dump() for item in items]


def test_answers_pass_the_stores_checks_and_score_the_sus() -> None:
    background = p.default_background_questions()
    post_study = p.default_post_study_questions()
    experience = Experience(practice_speeds=[38.0, 45.0], agent_speeds=[52.0, 40.0])
    for profile in make_profiles(12, seed=9):
        answers = background_answers(profile, _questions(background))
        assert rules.check_answers(background, answers)["age"] == profile.background.age
        post = post_study_answers(profile, _questions(post_study), experience)
        checked = rules.check_answers(post_study, post)
        assert 0 <= rules.scores(checked)["sus_sum"] <= 40
        assert post == post_study_answers(profile, _questions(post_study), experience)


def test_unknown_questions_get_typed_answers() -> None:
    questions = [
        p.SurveyQuestion(id="handedness", text="Which hand?", kind="choice",
                         options=["left", "right"]),
        p.SurveyQuestion(id="hours", text="Hours of sleep?", kind="number", minimum=0,
                         maximum=24),
        p.SurveyQuestion(id="mood", text="Mood?", kind="likert", minimum=1, maximum=9,
                         labels=["bad", "good"]),
        p.SurveyQuestion(id="notes", text="Notes?", kind="text", required=False),
    ]
    profile = make_profile(0, seed=0)
    answers = post_study_answers(profile, _questions(questions), Experience())
    rules.check_answers(questions, answers)
    assert answers["handedness"] in ("left", "right")
    assert 0 <= answers["hours"] <= 24 and 1 <= answers["mood"] <= 9
