"""A drive's trajectory as the store keeps it: one npz layout for every rollout.

float32 arrays `x`, `y`, `angle`, `speed` (T,), `actions` (T, 3: steer, gas, brake) and one
`readout_<name>` (T,) per readout, written with `np.savez_compressed`, never pickled. The trainer's
nominal drive and the gateway's test drives both write it with `pack_trajectory`; the browser's
replay and the exports read it. This module imports numpy only.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import numpy as np

from interpretrt.carracing.spaces import N_ACTIONS

#: The key of each readout's array.
READOUT_PREFIX = "readout_"


def pack_trajectory(x: Sequence[float] | np.ndarray, y: Sequence[float] | np.ndarray,
                    angle: Sequence[float] | np.ndarray, speed: Sequence[float] | np.ndarray,
                    actions: Sequence[Sequence[float]] | np.ndarray,
                    readouts: Mapping[str, Sequence[float] | np.ndarray]) -> bytes:
    """The npz bytes of one trajectory; `actions` is (T, 3)."""
    arrays = {"x": x, "y": y, "angle": angle, "speed": speed,
              **{f"{READOUT_PREFIX}{name}": values for name, values in readouts.items()}}
    packed = {key: np.asarray(values, np.float32) for key, values in arrays.items()}
    packed["actions"] = np.asarray(actions, np.float32).reshape(-1, N_ACTIONS)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **packed)  # type: ignore[arg-type]  # numpy: **kwds vs allow_pickle
    return buffer.getvalue()
