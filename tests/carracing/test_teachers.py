"""Scripted teachers: the expert laps fast, each layperson profile shows its imperfection."""

from __future__ import annotations

import numpy as np
import pytest

from interpretrt.carracing.start import StartConfig
from interpretrt.carracing.teachers import (
    TEACHERS,
    ExpertTeacher,
    Teacher,
    drive_demonstration,
    expert_policy,
)
from interpretrt.demonstration import Demonstration

SEEDS = (0, 1, 2)


@pytest.fixture(scope="module")
def expert_runs() -> dict[int, dict]:
    return {seed: drive_demonstration("expert", seed, seed=seed).metrics for seed in SEEDS}


def test_registry_builds_teachers() -> None:
    assert {"expert", "delayed", "shaky", "slow", "fast", "corner_cutter", "drifter",
            "partial"} <= set(TEACHERS)
    for name, factory in TEACHERS.items():
        teacher = factory()
        assert isinstance(teacher, Teacher) and teacher.name == name and teacher.description


def test_expert_policy_is_a_batch_policy() -> None:
    from interpretrt.carracing.observation import synthetic_observation

    states = [synthetic_observation(offset=o, speed=40, curvature=c)
              for o, c in ((0.0, 0.0), (0.1, 0.0), (-0.1, 0.1))]
    tiles = np.stack([s[0] for s in states])
    indicators = np.stack([s[1] for s in states])
    actions = expert_policy(tiles, indicators)
    assert actions.shape == (3, 3) and actions.dtype == np.float32
    one = ExpertTeacher()
    one.reset(0)
    for row in range(3):
        np.testing.assert_array_equal(actions[row], one.act(tiles[row], indicators[row]))
    assert actions[0, 0] == pytest.approx(0.0, abs=1e-6)
    assert actions[1, 0] > 0  # left of centre: steer right
    assert actions[2, 0] < 0  # right of centre in a left bend: steer left


@pytest.mark.slow
def test_expert_laps_fast(expert_runs: dict[int, dict]) -> None:
    completed = [m for m in expert_runs.values() if m["completed"]]
    assert len(completed) >= len(SEEDS) - 1
    assert all(m["eas"] > 50 for m in completed)
    assert np.mean([m["eas"] for m in expert_runs.values()]) > 55


@pytest.mark.slow
def test_drive_demonstration_records_the_run(expert_runs: dict[int, dict]) -> None:
    demo = drive_demonstration("expert", 0, start=StartConfig(tile=40, speed=30), seed=0)
    assert isinstance(demo, Demonstration) and demo.source == "teacher:expert"
    assert demo.start == StartConfig(tile=40, speed=30) and demo.track_seed == 0
    assert demo.metrics is not None and demo.metrics["completed"]
    assert len(demo) == demo.metrics["steps"]
    back = Demonstration.from_npz(demo.to_npz())
    np.testing.assert_array_equal(back.actions, demo.actions)


def profile_runs(name: str, seeds: tuple[int, ...] = SEEDS) -> list[dict]:
    return [drive_demonstration(name, seed, seed=seed).metrics for seed in seeds]


def mean(runs: list[dict], key: str) -> float:
    return float(np.mean([run[key] for run in runs]))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["delayed", "shaky", "slow", "corner_cutter", "drifter"])
def test_profile_is_slower_than_the_expert(name: str, expert_runs: dict[int, dict]) -> None:
    runs = profile_runs(name)
    assert mean(runs, "eas") < mean(list(expert_runs.values()), "eas") - 3


@pytest.mark.slow
@pytest.mark.parametrize("name", ["drifter", "corner_cutter", "fast", "delayed"])
def test_profile_leaves_the_road(name: str, expert_runs: dict[int, dict]) -> None:
    assert mean(list(expert_runs.values()), "off_track_s") < 0.1
    assert mean(profile_runs(name), "off_track_s") > 0.2


@pytest.mark.slow
def test_partial_teacher_shows_a_segment() -> None:
    demo = drive_demonstration("partial", 1, seed=4)
    assert 75 <= len(demo) <= 250 and not demo.metrics["completed"]


@pytest.mark.slow
def test_teachers_are_seeded() -> None:
    first = drive_demonstration("shaky", 2, seed=9, max_steps=120)
    second = drive_demonstration("shaky", 2, seed=9, max_steps=120)
    other = drive_demonstration("shaky", 2, seed=10, max_steps=120)
    np.testing.assert_array_equal(first.actions, second.actions)
    assert not np.array_equal(first.actions, other.actions)


def test_unknown_teacher_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown teacher 'pro'"):
        drive_demonstration("pro", 0)


@pytest.mark.slow
def test_gamepad_driver_is_a_human_below_the_practice_bar() -> None:
    # The independent demonstrator of #13: finishes laps, but slowly (below the paper's 42)
    runs = profile_runs("gamepad", seeds=(0, 1, 3))
    assert sum(run["completed"] for run in runs) >= 2
    assert 20 < mean(runs, "eas") < 42


def test_gamepad_driver_presses_not_proportional() -> None:
    # Another family than the expert: the stick takes a few positions, the triggers two each.
    demo = drive_demonstration("gamepad", 1, seed=2, max_steps=300)
    assert len(set(np.round(demo.actions[:, 0], 4))) <= 5
    assert set(demo.actions[:, 1].tolist()) <= {0.0, float(np.float32(0.3))}
    assert set(demo.actions[:, 2].tolist()) <= {0.0, float(np.float32(0.1))}
    again = drive_demonstration("gamepad", 1, seed=2, max_steps=300)
    np.testing.assert_array_equal(demo.actions, again.actions)
