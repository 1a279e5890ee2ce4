"""The restructurer: instructions in, a checked policy structure out.

Public names (loaded on first use, so importing the package stays light for the Celery worker):

- `restructure`, `RestructureResult` (``pipeline``): the one entry point;
- `OfflineRestructurer` (``offline``): the built-in concept library;
- `OpenAIChatProvider` (``openai_provider``): any OpenAI-compatible endpoint;
- `LLMSettings` (``settings``): the ``INTERPRET_LLM_*`` configuration;
- `RestructureFailed`, `ProviderError` (``errors``).
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "restructure": "pipeline",
    "RestructureResult": "pipeline",
    "OfflineRestructurer": "offline",
    "OpenAIChatProvider": "openai_provider",
    "LLMSettings": "settings",
    "RestructureFailed": "errors",
    "ProviderError": "errors",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{module}"), name)


def __dir__() -> list[str]:
    return sorted(__all__)
