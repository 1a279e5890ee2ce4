"""Fine-tuning past the demonstrations (policy/finetune.py): faster on its track, within the box."""

from __future__ import annotations

import math

import pytest

from interpretrt.policy.artifact import load_artifact, save_artifact
from interpretrt.policy.finetune import (
    FACTOR,
    GUARD_CANDIDATES,
    Box,
    FinetuneConfig,
    build_box,
    describe_change,
    drive_candidates,
    finetune,
    finetune_runs,
    guard_runs,
    score,
    used_value,
)
from interpretrt.policy.param_forms import parameter_forms
from interpretrt.policy.training import prior_artifact

INSTRUCTIONS = ["stay in the middle of the road", "slow down before sharp corners",
                "go fast on the straights"]


def test_the_box_keeps_sign_and_size_and_holds_what_it_must() -> None:
    learned = {"v_corner": 0.35, "w_damp": -3.9, "w_traction": [1.6], "steer_lock": 0.4,
               "v_cap": 0.6, "faded": 0.001, "frozen": 0.3, "table": [0.1, 0.2]}
    forms = {"w_damp": "softplus"}
    box, held = build_box(learned, forms, trainable=["v_corner", "w_damp", "w_traction",
                                                     "steer_lock", "v_cap", "faded", "table"])
    assert box.names == ("v_corner", "w_damp", "w_traction")
    assert set(held) == {"steer_lock", "v_cap", "faded", "frozen"}
    for z in ([-1.0] * 3, [1.0] * 3, [5.0, -7.0, 0.3]):  # out of the box is clipped to it
        stored = box.values(z)
        for name, trained, form in zip(box.names, box.trained, box.forms, strict=True):
            before, after = used_value(form, trained), used_value(form, stored[name])
            assert after * before > 0  # the sign the structure computes with never turns
            assert 1 / FACTOR - 1e-9 <= after / before <= FACTOR + 1e-9
    assert box.values([0.0] * 3)["w_damp"] == pytest.approx(-3.9, abs=1e-9)


def test_a_change_in_the_pages_words() -> None:
    change = describe_change("v_corner", 0.35, 0.48)
    assert change.words == ("Practising on your track, it learned to take bends faster: "
                            "corner speed 35 \u2192 48.")
    assert change.shown
    assert not describe_change("w_offset", 0.040, 0.041).shown  # rounding hides it
    assert "look closer ahead" in describe_change("look_base", 0.3, 0.25).words


def test_the_score_is_the_speed_with_a_price_for_the_grass() -> None:
    assert score([(400.0, 0.0, 8.0), (200.0, 0.0, 8.0)]) == pytest.approx(37.5)
    assert score([(400.0, 2.0, 8.0)]) == pytest.approx(50.0 - 10.0)
    assert score(None) == -math.inf


def _detuned(factors: dict[str, float]) -> bytes:
    from interpretrt.restructurer.offline import OfflineRestructurer

    structure = OfflineRestructurer().restructure(INSTRUCTIONS)
    artifact = load_artifact(prior_artifact(structure.code, {
        "description": structure.description}))
    for name, factor in factors.items():
        artifact.weights[f"core.{name}"] = artifact.weights[f"core.{name}"] * factor
        artifact.learned_params[name] = artifact.weights[f"core.{name}"].tolist()
    return save_artifact(artifact)


@pytest.mark.slow
def test_fine_tuning_makes_a_detuned_structure_faster_within_its_box(
        warm_sandbox: float) -> None:
    from interpretrt.carracing.start import StartConfig

    # a structure told to crawl: both speeds of its plan far below what the car can do
    detuned = _detuned({"v_straight": 0.6, "v_corner": 0.7})
    starts = [StartConfig(speed=40.0), StartConfig(fraction=0.3, speed=20.0),
              StartConfig(fraction=0.6, speed=0.0), StartConfig(fraction=0.8, speed=10.0)]
    config = FinetuneConfig(budget_s=60.0, max_evaluations=25, popsize=8, seed=0)
    result = finetune(detuned, 0, starts, config)
    assert result.improved and result.score_after >= result.score_before + 3.0
    assert result.evaluations <= 25 and result.generations >= 1

    before, after = load_artifact(detuned), load_artifact(result.artifact)
    forms = parameter_forms(after.code)
    for name in result.tuned:
        old = used_value(forms.get(name, "signed"), _scalar(before.learned_params[name]))
        new = used_value(forms.get(name, "signed"), _scalar(after.learned_params[name]))
        assert 1 / FACTOR - 1e-4 <= new / old <= FACTOR + 1e-4, name
        assert after.weights[f"core.{name}"].item() == pytest.approx(
            _scalar(after.learned_params[name]))
    for name in result.held:  # the steering lock and the frozen threshold stay as they were
        assert after.learned_params[name] == before.learned_params[name]
    assert after.initial_params == before.initial_params  # the prior is still the restructurer's

    section = after.sections["finetune"]
    assert section["messages"] == result.messages() and section["messages"][0].startswith(
        "After learning from your drives it practised on your track")
    assert any("\u2192" in text for text in section["messages"][1:])
    # the stored artefact really drives as scored: its drives give the score the search saw
    (drives,) = drive_candidates(result.artifact, [{}], finetune_runs(0, starts, config))
    assert score(drives) == pytest.approx(result.score_after, abs=1e-6)


@pytest.mark.slow
def test_without_a_better_candidate_the_trained_values_are_kept(warm_sandbox: float) -> None:
    from interpretrt.carracing.start import StartConfig

    trained = _detuned({})
    result = finetune(trained, 0, [StartConfig(speed=40.0)],
                      FinetuneConfig(budget_s=60.0, max_evaluations=3, popsize=2,
                                     sigma0=0.01, drive_steps=60))
    # two near copies of the trained values on one short straight: nothing beats it by 0.5
    assert result.evaluations == 3 and not result.improved and result.artifact == trained
    assert result.messages()[0].endswith("so its numbers stay as it learned them from you.")


def _scalar(value: object) -> float:
    while isinstance(value, list):
        value = value[0]
    assert isinstance(value, float)
    return value


def test_settings_out_of_range_are_refused() -> None:
    with pytest.raises(ValueError, match="out of range"):
        FinetuneConfig(budget_s=0)
    assert isinstance(Box((), (), (), ()).values([]), dict)


def test_the_noise_guard_drives_the_search_starts_on_noise_streams_of_its_own() -> None:
    from interpretrt.carracing.start import StartConfig
    from interpretrt.carracing.suite_conditions import suite_runs

    starts = [StartConfig(speed=40.0), StartConfig(fraction=0.3, speed=20.0),
              StartConfig(fraction=0.6, speed=0.0), StartConfig(fraction=0.8, speed=10.0)]
    config = FinetuneConfig(guard_drives=8)
    runs = finetune_runs(3, starts, config)
    guard = guard_runs(runs, config)
    assert [r.noise for r in guard] == ["low"] * 4 + ["high"] * 4
    assert [r.start for r in guard] == [r.start for r in runs] * 2
    assert {r.track_seed for r in guard} == {3} and {r.max_steps for r in guard} == {200}
    evaluated = {(r.noise, r.noise_seed) for r in suite_runs(3, "paper") if r.noise}
    assert len({r.noise_seed for r in guard}) == 8
    assert not {(r.noise, r.noise_seed) for r in guard} & evaluated
    assert guard_runs(runs, FinetuneConfig()) == []  # off by default: the trainer's
    with pytest.raises(ValueError, match="out of range"):
        FinetuneConfig(guard_drives=65)


@pytest.mark.slow
def test_the_noise_guard_keeps_only_a_candidate_no_worse_under_noise(
        warm_sandbox: float) -> None:
    from interpretrt.carracing.start import StartConfig

    detuned = _detuned({"v_straight": 0.6, "v_corner": 0.7})  # surely something is faster
    starts = [StartConfig(speed=40.0), StartConfig(fraction=0.5, speed=0.0)]
    config = FinetuneConfig(budget_s=60.0, max_evaluations=17, popsize=8, seed=0,
                            guard_drives=4)
    result = finetune(detuned, 0, starts, config)
    assert result.guard_before is not None and result.guard_seconds > 0
    noisy = guard_runs(finetune_runs(0, starts, config), config)
    (trained,) = drive_candidates(detuned, [{}], noisy)
    assert score(trained) == pytest.approx(result.guard_before, abs=1e-6)
    if result.improved:
        # the kept values drive the guard's noisy drives no worse than the trained ones
        (kept,) = drive_candidates(result.artifact, [{}], noisy)
        assert score(kept) == pytest.approx(result.guard_after, abs=1e-6)
        assert result.guard_after >= result.guard_before
        assert result.guard_rejected < GUARD_CANDIDATES
    else:
        assert result.artifact == detuned and result.guard_rejected >= 1
        assert "shaky" in result.messages()[0]
