"""Fixtures of the hostile-corpus tests: a secret in the environment, SIGUSR1 counted, a Host."""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.hostile.corpus import CANARY, CANARY_ENV, Host, host, install_signal_recorder


@pytest.fixture(scope="session", autouse=True)
def secret_environment() -> Iterator[None]:
    """A canary secret in this process's environment before any sandbox or CLI starts, where a
    worker holds its LLM API key and store token; and SIGUSR1 counted instead of fatal."""
    previous_env = os.environ.get(CANARY_ENV)
    previous_handler = signal.getsignal(signal.SIGUSR1)
    os.environ[CANARY_ENV] = CANARY
    install_signal_recorder()
    yield
    signal.signal(signal.SIGUSR1, previous_handler)
    if previous_env is None:
        os.environ.pop(CANARY_ENV, None)
    else:
        os.environ[CANARY_ENV] = previous_env


@pytest.fixture
def watched(tmp_path: Path) -> Iterator[Host]:
    with host(tmp_path) as resources:
        yield resources
