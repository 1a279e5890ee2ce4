"""Which policy drives a REST request: a scripted teacher by name, or a trained policy artefact.

Holds `teacher_policy(name)` (a picklable factory target: evaluation workers build the teacher
themselves) and the sandbox body that loads an artefact inside the child process, since an
artefact may hold LLM-written code that never runs in the service's own process.
"""

from __future__ import annotations

import importlib.util
from typing import Any

from interpretrt.carracing.rollout import rollout
from interpretrt.carracing.start import StartConfig
from interpretrt.carracing.suite import teacher_batch_policy


class UnknownTeacher(ValueError):
    """No batch teacher of that name."""


def teacher_policy(name: str) -> Any:
    """The BatchPolicy of a teacher; `UnknownTeacher` naming the choices otherwise."""
    try:
        return teacher_batch_policy(name)
    except ValueError as error:
        raise UnknownTeacher(str(error)) from None


def artifacts_supported() -> bool:
    """Whether this installation has the policy runtime and sandbox that load artefacts."""
    return all(
        importlib.util.find_spec(f"interpretrt.policy.{name}") is not None
        for name in ("runtime", "sandbox")
    )


def rollout_artifact(
    artifact: bytes, track_seed: int, start: dict[str, Any], noise: str | None,
    noise_seed: int, max_steps: int,
) -> dict[str, Any]:
    """Sandbox body: load the artefact here, in the child, and return the replay JSON."""
    from interpretrt.policy.runtime import load_batch_policy

    policy = load_batch_policy(artifact)
    trajectory = rollout(policy, track_seed, StartConfig.from_dict(start), noise, max_steps,
                         noise_seed=noise_seed)
    return trajectory.to_dict()
