"""The observation and action boxes, the one definition every part reads.

An observation is `tiles` (8 tiles ahead x 7 features) and `indicators` (7), every value in
[-1, 1]. An action is (steer, gas, brake): steer in [-1, 1], gas and brake in [0, 1], float32.
The environment's spaces, the demonstration format's checks, the rollouts' and the policy
runtime's clipping, the structure probes, the simulator's live-action check and the Minari
export's spaces all take their numbers from here. This module imports numpy only.
"""

from __future__ import annotations

import numpy as np

N_TILES_AHEAD = 8
N_TILE_FEATURES = 7
N_INDICATORS = 7
#: Every observation value lies in [OBSERVATION_LOW, OBSERVATION_HIGH] (clipped by construction).
OBSERVATION_LOW, OBSERVATION_HIGH = -1.0, 1.0

ACTION_NAMES = ("steer", "gas", "brake")
N_ACTIONS = len(ACTION_NAMES)


def _read_only(values: list[float]) -> np.ndarray:
    array = np.array(values, dtype=np.float32)
    array.flags.writeable = False  # shared by every importer: nobody may change the box
    return array


ACTION_LOW = _read_only([-1.0, 0.0, 0.0])
ACTION_HIGH = _read_only([1.0, 1.0, 1.0])
