"""Rollouts: the per-step record, the replay JSON, the training view, and bad policies."""

from __future__ import annotations

import json

import numpy as np
import pytest

from interpretrt.carracing.rollout import PolicyOutputError, Trajectory, rollout
from interpretrt.carracing.start import NOMINAL_START, StartConfig
from interpretrt.demonstration import Demonstration
from tests.simulator.policies import centre_follower


@pytest.fixture(scope="module")
def trajectory() -> Trajectory:
    return rollout(centre_follower, 5, StartConfig(fraction=0.3, speed=30.0), max_steps=80)


def test_a_rollout_records_every_step(trajectory: Trajectory) -> None:
    assert len(trajectory) == 80 == trajectory.metrics["steps"]
    for name in ("x", "y", "angle", "speed"):
        assert getattr(trajectory, name).shape == (80,)
    assert trajectory.actions.shape == (80, 3) and trajectory.actions.dtype == np.float32
    assert trajectory.tiles.shape == (80, 8, 7) and trajectory.indicators.shape == (80, 7)
    assert set(trajectory.readouts) == {"speed", "average_speed", "distance_to_centre", "angle"}
    assert trajectory.speed[0] == pytest.approx(30.0, abs=0.5)
    # the car moves: consecutive poses differ by about speed * dt
    step = np.hypot(np.diff(trajectory.x), np.diff(trajectory.y))
    assert np.all(step > 0.5) and np.all(step < 4.0)
    assert trajectory.metrics["progress"] > 0 and not trajectory.metrics["completed"]


def test_the_replay_json_is_compact_and_complete(trajectory: Trajectory) -> None:
    replay = trajectory.to_dict()
    text = json.dumps(replay, allow_nan=False)
    assert len(text) < 200 * len(trajectory)  # a few numbers per step, rounded
    assert replay["steps"] == 80 and replay["dt"] == pytest.approx(0.04)
    assert len(replay["pose"]["x"]) == len(replay["actions"]["gas"]) == 80
    assert len(replay["readouts"]["distance_to_centre"]) == 80
    assert replay["start"] == StartConfig(fraction=0.3, speed=30.0).to_dict()
    assert replay["metrics"]["steps"] == 80


def test_observations_make_a_valid_demonstration(trajectory: Trajectory) -> None:
    demo = Demonstration.from_npz(trajectory.to_demonstration("teacher:centre").to_npz())
    assert len(demo) == 80 and demo.track_seed == 5
    np.testing.assert_array_equal(demo.actions, trajectory.actions)


def test_same_rollout_twice_is_identical() -> None:
    first = rollout(centre_follower, 2, NOMINAL_START, max_steps=40)
    second = rollout(centre_follower, 2, NOMINAL_START, max_steps=40)
    np.testing.assert_array_equal(first.x, second.x)
    assert first.metrics == second.metrics


def test_actions_out_of_the_box_are_clipped() -> None:
    wild = lambda tiles, ind: np.tile([5.0, 3.0, -2.0], (len(tiles), 1))  # noqa: E731
    trajectory = rollout(wild, 2, max_steps=5)
    assert trajectory.actions.tolist() == [[1.0, 1.0, 0.0]] * 5


@pytest.mark.parametrize(
    "output", [np.full((1, 3), np.nan), np.zeros((1, 2)), np.zeros((2, 3)), np.zeros(3)]
)
def test_a_bad_policy_output_is_an_error_of_the_policy(output: np.ndarray) -> None:
    with pytest.raises(PolicyOutputError, match="policy"):
        rollout(lambda tiles, ind: output, 2, max_steps=5)


def test_a_start_past_the_track_end_is_refused() -> None:
    with pytest.raises(ValueError, match="tile"):
        rollout(centre_follower, 2, StartConfig(tile=100_000), max_steps=5)
