"""The offline library's steering and speed laws: probe behaviour and real laps, untrained."""

from __future__ import annotations

from typing import Any

import pytest

from interpretrt.carracing.observation import WHEEL_ANGLE_LIMIT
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
    # turned 2.5 rad to the left, the road lies behind to the right: full lock right (+0.4 rad:
    # the steer action is a wheel angle, nothing beyond the lock), brake
    lock = pytest.approx(WHEEL_ANGLE_LIMIT, abs=1e-6)
    assert probed["turned_left_far"][0] == lock and probed["turned_left_far"][2] > 0.3
    assert -probed["turned_right_far"][0] == lock and probed["turned_right_far"][2] > 0.3


def test_steering_never_asks_beyond_the_lock(probed: dict) -> None:
    for name, (steer, _, _) in probed.items():
        assert abs(steer) <= WHEEL_ANGLE_LIMIT + 1e-6, (name, steer)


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
    # positive steer is right: a left bend asks for a left (negative) wheel angle. The bend of
    # curvature 0.15 rad per tile has a radius of 0.7 track units, which a wheelbase of 0.097
    # takes at about 0.14 rad (atan(0.097 / 0.7)): the pursuit law asks for about that
    assert -0.25 < probed["left_bend"][0] < -0.06 and 0.06 < probed["right_bend"][0] < 0.25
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


STEERING_MAGNITUDES = ("w_offset", "w_heading", "w_damp")


def _cloning_batch(seed: int) -> tuple[Any, Any, Any]:
    """64 varied states on and around the road, and the expert's actions in them."""
    import numpy as np

    from interpretrt.carracing.observation import synthetic_observation
    from interpretrt.carracing.teachers import expert_policy

    rng = np.random.default_rng(seed)
    states = [synthetic_observation(offset=rng.uniform(-0.15, 0.15),
                                    heading=rng.uniform(-0.3, 0.3),
                                    speed=rng.uniform(20.0, 60.0),
                                    curvature=rng.uniform(-0.1, 0.1),
                                    angular_velocity=rng.uniform(-2.0, 2.0)) for _ in range(64)]
    tiles = np.stack([t for t, _ in states])
    indicators = np.stack([i for _, i in states])
    return tiles, indicators, expert_policy(tiles, indicators)


def _one_step_from(code: str, start: dict[str, float],
                   batch: tuple[Any, Any, Any]) -> dict[str, list[float]]:
    """Sandbox body: set the stored values in `start`, take one Adam step of behaviour cloning
    on `batch`; per name (gradient, stored value after the step)."""
    import torch

    from interpretrt.policy.optim import LeanAdam  # training's Adam (lr 1e-3, eps 1e-8)
    from interpretrt.policy.runtime import PolicyModel, load_structure

    tiles, indicators, target = (torch.from_numpy(array) for array in batch)
    model = PolicyModel(load_structure(code))
    with torch.no_grad():
        for name, value in start.items():
            getattr(model.core, name).fill_(value)
    optimizer = LeanAdam([(model.parameters(), 1e-3)])
    torch.nn.functional.mse_loss(model(tiles, indicators), target).backward()
    optimizer.step()
    return {name: [float(getattr(model.core, name).grad), float(getattr(model.core, name))]
            for name in start}


def test_a_steering_weight_at_the_boundary_still_learns() -> None:
    import math

    from interpretrt.policy.sandbox import run_sandboxed

    code = OfflineRestructurer(use_embedding=False).restructure(DEFAULT).code
    # where training left the "keep it in the middle" weight under abs(): 0.0005 (so the
    # softplus is stored at log(expm1(0.0005)) = -7.6)
    near_zero = math.log(math.expm1(0.0005))
    start = dict.fromkeys(STEERING_MAGNITUDES, near_zero)
    batch = _cloning_batch(0)
    moved = run_sandboxed(_one_step_from, code, start, batch, result=Any)
    for name, (grad, after) in moved.items():
        assert grad != 0.0, name
        assert abs(after - near_zero) > 5e-4, (name, after)  # a whole Adam step (lr 1e-3)
    # the form it replaces: a weight inside abs() that reached exactly 0 never moves again
    old = code
    for name in STEERING_MAGNITUDES:
        old = old.replace(f"nn.functional.softplus(self.{name})", f"torch.abs(self.{name})")
    stuck = run_sandboxed(_one_step_from, old, dict.fromkeys(STEERING_MAGNITUDES, 0.0), batch,
                          result=Any)
    assert all(grad == 0.0 and after == 0.0 for grad, after in stuck.values()), stuck
