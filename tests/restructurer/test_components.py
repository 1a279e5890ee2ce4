"""The offline library's steering and speed laws: probe behaviour and real laps, untrained."""

from __future__ import annotations

from typing import Any

import pytest

from interpretrt.restructurer.offline import OfflineRestructurer

DEFAULT = ["stay in the middle of the road", "slow down before sharp corners",
           "go fast on the straights"]

# (name, synthetic_observation keyword arguments)
STATES: tuple[tuple[str, dict[str, float]], ...] = (
    ("turned_left_far", {"heading": 2.5, "speed": 60.0}),
    ("turned_right_far", {"heading": -2.5, "speed": 60.0}),
    ("turned_left_still", {"heading": 2.5, "speed": 0.0}),
    ("straight_cruise", {"speed": 40.0}),
    ("straight_fast", {"speed": 95.0}),
    ("hairpin_still", {"speed": 0.0, "curvature": 0.3}),
    ("hairpin_fast", {"speed": 80.0, "curvature": 0.3}),
    ("left_bend", {"speed": 40.0, "curvature": 0.15}),
    ("right_bend", {"speed": 40.0, "curvature": -0.15}),
)


def _actions(code: str) -> dict[str, list[float]]:
    """Sandbox body: the structure's action in each of `STATES`."""
    import numpy as np

    from interpretrt.carracing.observation import synthetic_observation
    from interpretrt.policy.runtime import as_batch_policy, load_structure

    policy = as_batch_policy(load_structure(code))
    states = [synthetic_observation(**kwargs) for _, kwargs in STATES]
    actions = policy(np.stack([t for t, _ in states]), np.stack([i for _, i in states]))
    return {name: [float(v) for v in row] for (name, _), row in zip(STATES, actions, strict=True)}


@pytest.fixture(scope="module")
def probed() -> dict[str, list[float]]:
    from interpretrt.policy.sandbox import run_sandboxed

    code = OfflineRestructurer(use_embedding=False).restructure(DEFAULT).code
    return run_sandboxed(_actions, code, result=Any)


def test_turned_away_it_steers_hard_towards_the_road_and_slows(probed: dict) -> None:
    # turned 2.5 rad to the left, the road lies behind to the right: steer right (+), brake
    assert probed["turned_left_far"][0] > 0.8 and probed["turned_left_far"][2] > 0.3
    assert probed["turned_right_far"][0] < -0.8 and probed["turned_right_far"][2] > 0.3


def test_it_never_stalls(probed: dict) -> None:
    # standing still, even turned away or in a hairpin, it still gives gas (the v_grass floor)
    for name in ("turned_left_still", "hairpin_still"):
        steer, gas, brake = probed[name]
        assert gas > 0.05 and brake == 0.0, (name, probed[name])


def test_fast_on_straights_slow_before_sharp_corners(probed: dict) -> None:
    assert probed["straight_cruise"][1] > 0.5 and probed["straight_cruise"][2] == 0.0
    assert probed["straight_fast"][2] == 0.0  # "go fast on the straights": no brake at 95
    assert probed["hairpin_fast"][2] > 0.5 and probed["hairpin_fast"][1] == 0.0


def test_it_turns_with_the_road(probed: dict) -> None:
    # steer +1 is right: a left bend asks for a left (negative) command
    assert probed["left_bend"][0] < -0.1 and probed["right_bend"][0] > 0.1
    assert abs(probed["straight_cruise"][0]) < 0.01


def _lap(code: str, track_seed: int, start: dict[str, Any]) -> dict[str, Any]:
    """Sandbox body: one rollout of the untrained structure; its episode metrics."""
    from interpretrt.carracing.rollout import rollout
    from interpretrt.carracing.start import StartConfig
    from interpretrt.policy.runtime import as_batch_policy, load_structure

    policy = as_batch_policy(load_structure(code))
    trajectory = rollout(policy, track_seed=track_seed, start=StartConfig.from_dict(start))
    return dict(trajectory.metrics)


@pytest.mark.slow
@pytest.mark.parametrize(("track_seed", "start"), [
    (3, {"speed": 40.0}),
    # an edge-case start: turned 2.5 rad away from the road, standing still
    (5, {"tile": 30, "heading_offset": 2.5, "speed": 0.0}),
])
def test_untrained_fixed_structure_laps_a_real_track(track_seed: int, start: dict) -> None:
    from interpretrt.policy.sandbox import SandboxLimits, run_sandboxed

    code = OfflineRestructurer(use_embedding=False).restructure([]).code
    metrics = run_sandboxed(_lap, code, track_seed, start, result=Any,
                            limits=SandboxLimits(wall_seconds=120))
    assert metrics["completed"], metrics
    assert metrics["eas"] > 45.0, metrics
