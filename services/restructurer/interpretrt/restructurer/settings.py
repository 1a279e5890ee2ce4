"""Settings of the restructurer: which provider answers, how to reach an LLM, where to cache.

Every field is read from an environment variable with the prefix ``INTERPRET_LLM_`` (or a
``.env`` file), e.g. ``INTERPRET_LLM_PROVIDER=openai``, ``INTERPRET_LLM_BASE_URL=...``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Literal
from urllib.parse import urlsplit

from pydantic import Field, SecretStr, field_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

ProviderName = Literal["offline", "openai"]
#: The cache's folder inside the user's cache folder.
CACHE_SUBDIR = Path("interpret") / "restructurer"


def user_cache_dir() -> Path:
    """The platform's per-user cache folder for the restructurer, an absolute path.

    Linux and other Unix: `$XDG_CACHE_HOME/interpret/restructurer`, else `~/.cache/...`; macOS:
    `~/Library/Caches/...`; Windows: `%LOCALAPPDATA%\\interpret\\restructurer`. Never relative to
    the directory a command runs from (a cache under `./var` of wherever a command happened to
    start scatters copies around and is lost from the next directory).
    """
    if sys.platform == "win32":
        base = os.environ.get("LOCALAPPDATA") or str(Path.home() / "AppData" / "Local")
    elif sys.platform == "darwin":
        base = str(Path.home() / "Library" / "Caches")
    else:
        xdg = os.environ.get("XDG_CACHE_HOME", "")
        # the XDG spec ignores a relative value
        base = xdg if xdg and Path(xdg).is_absolute() else str(Path.home() / ".cache")
    return Path(base) / CACHE_SUBDIR


class LLMSettings(BaseSettings):
    """How the restructurer turns instructions into a structure."""

    model_config = SettingsConfigDict(env_prefix="INTERPRET_LLM_", env_file=".env", extra="ignore",
                                      hide_input_in_errors=True)

    provider: ProviderName = Field(
        "offline", description="`offline` (built in, no network) or `openai` (any "
        "OpenAI-compatible chat-completions endpoint).")
    base_url: str = Field("https://api.openai.com/v1",
                          description="Base URL of the endpoint; `/chat/completions` is appended.")
    model: str = Field("gpt-5-mini", description="Model name sent with each request.")
    api_key: SecretStr = Field(SecretStr(""), description="Bearer token; empty for local servers "
                               "that need none.")
    temperature: float | None = Field(
        None, description="Sampling temperature; unset leaves the server's default (some "
        "reasoning models refuse any other value).")
    timeout_s: float = Field(600.0, gt=0, description="Seconds to wait for a reply (per try).")
    max_retries: int = Field(4, ge=0, description="Retries after a 429, a 5xx or a timeout.")
    backoff_s: float = Field(1.0, ge=0, description="First retry delay; doubles each retry.")
    max_backoff_s: float = Field(60.0, ge=0, description="Longest delay between two tries.")
    backoff_jitter: float = Field(
        0.2, ge=0, le=1, description="Each delay is scaled by a random factor in [1 - jitter, "
        "1 + jitter], so that workers rate-limited together do not all retry at once.")
    stream: bool = Field(True, description="Ask for a streamed reply so progress can be shown.")
    max_repairs: int = Field(2, ge=0, le=5,
                             description="Times the LLM is asked to fix a reply that failed.")
    cache_dir: Path | None = Field(
        None, description="Folder of the result cache (an SQLite file); unset uses the user's "
        "cache folder (`$XDG_CACHE_HOME/interpret/restructurer`, else "
        "`~/.cache/interpret/restructurer`; `~/Library/Caches/...` on macOS, "
        "`%LOCALAPPDATA%` on Windows).")
    prompts_dir: Path | None = Field(
        None, description="Folder of the prompt templates; unset uses the checkout's `prompts/`.")
    cache_enabled: bool = Field(True, description="Reuse results for an unchanged prompt.")

    @field_validator("base_url")
    @classmethod
    def _base_url_is_http(cls, value: str) -> str:
        parts = urlsplit(value.strip())
        if parts.scheme not in ("http", "https") or not parts.netloc:
            guess = f" (did you mean 'http://{value.strip()}'?)" if "://" not in value else ""
            raise ValueError("must be an http:// or https:// address such as "
                             f"'https://api.openai.com/v1', not {value!r}{guess}")
        return value.strip().rstrip("/")

    @property
    def cache_path(self) -> Path:
        """The cache's folder: `cache_dir` (with `~` expanded) or the user's cache folder."""
        return self.cache_dir.expanduser() if self.cache_dir is not None else user_cache_dir()
