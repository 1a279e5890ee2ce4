"""A test drive's trajectory, from the simulator's JSON to the npz the store keeps for replays.

The store holds every rollout's trajectory in one layout (the train-and-test drive writes the
same): float arrays `x`, `y`, `angle`, `speed`, `actions` (T, 3) and one `readout_<name>` per
readout. Nothing here is pickled.
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np


def trajectory_npz(trajectory: dict[str, Any]) -> bytes | None:
    """The npz of a simulator trajectory (`Trajectory.to_dict()`), or None if it has no steps."""
    pose = trajectory.get("pose") or {}
    actions = trajectory.get("actions") or {}
    if not pose.get("x"):
        return None
    arrays: dict[str, np.ndarray] = {
        "x": np.asarray(pose["x"], np.float32),
        "y": np.asarray(pose["y"], np.float32),
        "angle": np.asarray(pose["angle"], np.float32),
        "speed": np.asarray(trajectory.get("speed", []), np.float32),
        "actions": np.stack([np.asarray(actions.get(name, []), np.float32)
                             for name in ("steer", "gas", "brake")], axis=1),
    }
    for name, values in (trajectory.get("readouts") or {}).items():
        arrays[f"readout_{name}"] = np.asarray(values, np.float32)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)  # type: ignore[arg-type]
    return buffer.getvalue()
