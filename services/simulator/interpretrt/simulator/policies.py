"""Which policy drives a REST request: a scripted teacher by name, or a trained policy artefact.

Holds `teacher_policy(name)` (a picklable factory target: evaluation workers build the teacher
themselves). An artefact may hold LLM-written code that never runs in the service's own process:
it is driven by `interpretrt.policy.drives` in a sandbox child.
"""

from __future__ import annotations

import importlib.util
from typing import Any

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
