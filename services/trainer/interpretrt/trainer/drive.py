"""The nominal test drive of a trained policy, and its trajectory as the store keeps it.

The drive itself runs in a sandbox child (`interpretrt.policy.drives`), which sends back numbers
only; this module turns the checked result into the npz the store keeps
(`interpretrt.carracing.trajectory_file`). It never imports the job system's Celery and Redis
clients into the sandbox child.
"""

from __future__ import annotations

from typing import Any

from interpretrt.carracing.trajectory_file import pack_trajectory


def nominal_drive(artifact: bytes, track_seed: int, max_steps: int) -> tuple[dict[str, Any],
                                                                               bytes]:
    """Drive the nominal start; returns the episode metrics and the trajectory as npz bytes."""
    from interpretrt.carracing.start import NOMINAL_START
    from interpretrt.policy.drives import drive_in_sandbox

    trajectory = drive_in_sandbox(artifact, track_seed, NOMINAL_START, max_steps=max_steps)
    npz = pack_trajectory(trajectory.x, trajectory.y, trajectory.angle, trajectory.speed,
                          trajectory.actions, trajectory.readouts)
    return dict(trajectory.metrics), npz
