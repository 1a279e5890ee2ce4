"""A test drive's trajectory, from the simulator's JSON to the npz the store keeps for replays
(the layout is `interpretrt.carracing.trajectory_file`'s, which the train-and-test drive writes
too)."""

from __future__ import annotations

from typing import Any

import numpy as np

from interpretrt.carracing.spaces import ACTION_NAMES
from interpretrt.carracing.trajectory_file import pack_trajectory


def trajectory_npz(trajectory: dict[str, Any]) -> bytes | None:
    """The npz of a simulator trajectory (`Trajectory.to_dict()`), or None if it has no steps."""
    pose = trajectory.get("pose") or {}
    actions = trajectory.get("actions") or {}
    if not pose.get("x"):
        return None
    return pack_trajectory(
        pose["x"], pose["y"], pose["angle"], trajectory.get("speed", []),
        np.stack([np.asarray(actions.get(name, []), np.float32) for name in ACTION_NAMES],
                 axis=1),
        trajectory.get("readouts") or {})
