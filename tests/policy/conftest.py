"""Fixtures of the policy tests: tight sandbox limits and a warm fork server."""

from __future__ import annotations

import pytest

from interpretrt.policy.sandbox import SandboxLimits, warm_up


@pytest.fixture(scope="session")
def warm_sandbox() -> float:
    """Start the fork server once for the session; returns how long that took."""
    return warm_up()


@pytest.fixture
def tight_limits(warm_sandbox: float) -> SandboxLimits:
    """Limits small enough that a hostile sample is stopped within about a second."""
    return SandboxLimits(cpu_seconds=2, wall_seconds=6, memory_mb=256)
