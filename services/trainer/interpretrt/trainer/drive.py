"""The nominal test drive of a trained policy, and its trajectory as the store keeps it.

The drive itself runs in a sandbox child (`interpretrt.policy.drives`), which sends back numbers
only; this module turns the checked result into the npz the store keeps. It never imports the job
system's Celery and Redis clients into the sandbox child.
"""

from __future__ import annotations

import io
from typing import Any

import numpy as np


def nominal_drive(artifact: bytes, track_seed: int, max_steps: int) -> tuple[dict[str, Any],
                                                                               bytes]:
    """Drive the nominal start; returns the episode metrics and the trajectory as npz bytes."""
    from interpretrt.carracing.start import NOMINAL_START
    from interpretrt.policy.drives import drive_in_sandbox

    trajectory = drive_in_sandbox(artifact, track_seed, NOMINAL_START, max_steps=max_steps)
    arrays = {"x": trajectory.x, "y": trajectory.y, "angle": trajectory.angle,
              "speed": trajectory.speed, "actions": trajectory.actions,
              **{f"readout_{name}": values for name, values in trajectory.readouts.items()}}
    buffer = io.BytesIO()
    # Any: to mypy a **dict could also fill savez_compressed's own allow_pickle flag.
    named: dict[str, Any] = {key: np.asarray(value) for key, value in arrays.items()}
    np.savez_compressed(buffer, **named)
    return dict(trajectory.metrics), buffer.getvalue()
