"""Settings of the restructurer: which provider answers, how to reach an LLM, where to cache.

Every field is read from an environment variable with the prefix ``INTERPRET_LLM_`` (or a
``.env`` file), e.g. ``INTERPRET_LLM_PROVIDER=openai``, ``INTERPRET_LLM_BASE_URL=...``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

ProviderName = Literal["offline", "openai"]


class LLMSettings(BaseSettings):
    """How the restructurer turns instructions into a structure."""

    model_config = SettingsConfigDict(env_prefix="INTERPRET_LLM_", env_file=".env", extra="ignore")

    provider: ProviderName = Field(
        "offline", description="`offline` (built in, no network) or `openai` (any "
        "OpenAI-compatible chat-completions endpoint).")
    base_url: str = Field("https://api.openai.com/v1",
                          description="Base URL of the endpoint; `/chat/completions` is appended.")
    model: str = Field("gpt-5-mini", description="Model name sent with each request.")
    api_key: str = Field("", description="Bearer token; empty for local servers that need none.")
    temperature: float | None = Field(
        None, description="Sampling temperature; unset leaves the server's default (some "
        "reasoning models refuse any other value).")
    timeout_s: float = Field(600.0, gt=0, description="Seconds to wait for a reply (per try).")
    max_retries: int = Field(4, ge=0, description="Retries after a 429, a 5xx or a timeout.")
    backoff_s: float = Field(1.0, ge=0, description="First retry delay; doubles each retry.")
    max_backoff_s: float = Field(60.0, ge=0, description="Longest delay between two tries.")
    stream: bool = Field(True, description="Ask for a streamed reply so progress can be shown.")
    max_repairs: int = Field(2, ge=0, le=5,
                             description="Times the LLM is asked to fix a reply that failed.")
    cache_dir: Path = Field(Path("var/restructurer"),
                            description="Folder of the result cache (an SQLite file).")
    prompts_dir: Path | None = Field(
        None, description="Folder of the prompt templates; unset uses the checkout's `prompts/`.")
    cache_enabled: bool = Field(True, description="Reuse results for an unchanged prompt.")
