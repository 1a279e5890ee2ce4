"""Fixtures for the environment tests."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from interpretrt.carracing.env import StructuredCarRacing

#: The track most hand-computed cases use.
TRACK_SEED = 3


@pytest.fixture
def env() -> Iterator[StructuredCarRacing]:
    environment = StructuredCarRacing()
    yield environment
    environment.close()
