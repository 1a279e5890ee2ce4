"""Fixtures of the restructurer tests: settings pointing at a loopback chat server."""

from __future__ import annotations

from pathlib import Path

import pytest

from interpretrt.restructurer.settings import LLMSettings
from tests.restructurer.chat_server import ChatServer


def loopback_settings(server: ChatServer, tmp_path: Path, **overrides: object) -> LLMSettings:
    """Settings for the `openai` provider at the loopback server, with short, exact waits."""
    values: dict[str, object] = {
        "provider": "openai", "base_url": server.base_url, "model": "loopback-model",
        "api_key": "test-key", "timeout_s": 2.0, "max_retries": 3, "backoff_s": 0.05,
        "max_backoff_s": 1.0, "backoff_jitter": 0.0, "cache_dir": tmp_path / "cache",
        "stream": True,
    }
    values.update(overrides)
    return LLMSettings(**values)  # type: ignore[arg-type]


@pytest.fixture(autouse=True)
def isolated_env(monkeypatch: pytest.MonkeyPatch) -> None:
    """No INTERPRET_LLM_* from the developer's shell leaks into a test."""
    import os

    for name in list(os.environ):
        if name.startswith("INTERPRET_LLM_"):
            monkeypatch.delenv(name)
