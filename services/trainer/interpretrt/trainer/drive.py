"""The sandbox body of the nominal test drive, in a module of its own.

A sandbox child imports the module of the function it runs; this one imports only what the fork
server has loaded already (numpy, the environment, the policy runtime), never the job system's
Celery and Redis clients, which have no place in a process that runs untrusted code.
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np


def nominal_drive(artifact: bytes, track_seed: int, max_steps: int) -> tuple[dict[str, Any],
                                                                               bytes]:
    """Drive the nominal start; returns the episode metrics and the trajectory as npz bytes."""
    from interpretrt.carracing.rollout import rollout
    from interpretrt.carracing.start import NOMINAL_START
    from interpretrt.policy.runtime import load_batch_policy

    trajectory = rollout(load_batch_policy(artifact), track_seed, NOMINAL_START,
                         max_steps=max_steps)
    arrays = {"x": trajectory.x, "y": trajectory.y, "angle": trajectory.angle,
              "speed": trajectory.speed, "actions": trajectory.actions,
              **{f"readout_{name}": values for name, values in trajectory.readouts.items()}}
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **{key: np.asarray(value) for key, value in arrays.items()})
    return dict(trajectory.metrics), buffer.getvalue()
