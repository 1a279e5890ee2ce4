"""The store's configuration: one pydantic-settings class.

The database comes from `INTERPRET_DATABASE_URL`, or plain `DATABASE_URL` as hosting platforms
set it; everything else is `INTERPRET_STORE_*`. Outside development the store refuses to start
with the well-known development token.
"""

from __future__ import annotations

from typing import Literal

from pydantic import AliasChoices, Field, SecretStr, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

#: The token every development checkout shares; refused outside development.
DEFAULT_STORE_TOKEN = "dev-store-token"


class StoreSettings(BaseSettings):
    """Where the store keeps its data, where it listens and which token it accepts."""

    model_config = SettingsConfigDict(env_prefix="INTERPRET_STORE_", env_file=".env",
                                      extra="ignore", populate_by_name=True,
                                      hide_input_in_errors=True)

    environment: Literal["development", "test", "production"] = "development"
    database_url: str = Field(
        "sqlite:///./interpret-store.db",
        validation_alias=AliasChoices("INTERPRET_DATABASE_URL", "DATABASE_URL", "database_url"),
    )
    host: str = "127.0.0.1"
    port: int = Field(8001, ge=0, le=65535)
    #: The shared internal token the gateway and the workers send in `X-Interpret-Store-Token`.
    token: SecretStr = Field(DEFAULT_STORE_TOKEN, min_length=8, validate_default=True)
    #: Largest safetensors artefact, trajectory npz or thumbnail accepted, in bytes
    #: (demonstrations have their own limit in `interpretrt.demonstration`).
    max_blob_bytes: int = Field(64 * 1024 * 1024, ge=1024)
    log_level: str = "info"
    #: uvicorn's access log, one line per request. Off by default: the store is internal, its
    #: callers log what they asked, and the line costs the store a share of every read.
    access_log: bool = False
    #: uvicorn worker processes. The store keeps nothing in memory between requests, so workers
    #: share the load freely: SQLite serialises their writes (WAL, `BEGIN IMMEDIATE`) and their
    #: reads never wait.
    workers: int = Field(1, ge=1, le=32)

    @model_validator(mode="after")
    def _refuse_default_token_outside_development(self) -> StoreSettings:
        token = self.token.get_secret_value()
        if self.environment != "development" and token == DEFAULT_STORE_TOKEN:
            raise ValueError(
                "INTERPRET_STORE_TOKEN is the development default but INTERPRET_STORE_ENVIRONMENT"
                f" is {self.environment!r}: set a secret token (for example "
                "`python -c 'import secrets; print(secrets.token_urlsafe(32))'`)"
            )
        return self
