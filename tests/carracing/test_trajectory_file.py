"""One trajectory npz layout (`carracing.trajectory_file`): the trainer writes it from a
`Trajectory`, the gateway from the simulator's JSON of one, and both give the same arrays."""

from __future__ import annotations

import io

import numpy as np

from interpretrt.carracing.rollout import rollout
from interpretrt.carracing.trajectory_file import pack_trajectory
from interpretrt.gateway.trajectories import trajectory_npz


def _arrays(data: bytes) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(data), allow_pickle=False) as npz:
        return {key: npz[key] for key in npz.files}


def test_both_writers_give_one_layout() -> None:
    def steady(tiles: np.ndarray, indicators: np.ndarray) -> np.ndarray:
        return np.tile(np.array([0.0, 0.5, 0.0], np.float32), (len(tiles), 1))

    trajectory = rollout(steady, track_seed=3, max_steps=20)
    packed = _arrays(pack_trajectory(trajectory.x, trajectory.y, trajectory.angle,
                                     trajectory.speed, trajectory.actions, trajectory.readouts))
    steps = len(trajectory)
    assert {"x", "y", "angle", "speed", "actions"} <= set(packed)
    assert packed["actions"].shape == (steps, 3) and packed["x"].shape == (steps,)
    assert all(array.dtype == np.float32 for array in packed.values())
    assert {key for key in packed if key.startswith("readout_")} == {
        f"readout_{name}" for name in trajectory.readouts}
    from_json = _arrays(trajectory_npz(trajectory.to_dict()) or b"")
    assert set(from_json) == set(packed)
    for key, array in packed.items():
        # the JSON rounds to what a screen shows (3 decimals)
        np.testing.assert_allclose(from_json[key], array, atol=5e-3, err_msg=key)


def test_no_steps_is_no_file() -> None:
    assert trajectory_npz({"pose": {"x": []}}) is None
