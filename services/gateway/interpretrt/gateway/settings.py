"""The gateway's configuration: one pydantic-settings class read from `INTERPRET_GATEWAY_*`.

It refuses to build outside development while the experimenter key is still the well-known
default, so a lab deployment cannot go live with a key that is printed in the docs.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from interpretrt.demonstration import MAX_NPZ_BYTES

#: The experimenter key every development checkout shares; never valid outside development.
DEFAULT_EXPERIMENTER_KEY = "dev-experimenter-key"


class GatewaySettings(BaseSettings):
    """Where the gateway listens, whom it trusts and which services it talks to."""

    model_config = SettingsConfigDict(env_prefix="INTERPRET_GATEWAY_", env_file=".env",
                                      extra="ignore")

    #: Anything but `development` refuses the default experimenter key.
    environment: Literal["development", "test", "production"] = "development"
    #: Address uvicorn binds to.
    host: str = "127.0.0.1"
    #: Port uvicorn listens on.
    port: int = Field(8000, ge=0, le=65535)
    #: uvicorn's log level.
    log_level: str = "info"
    #: uvicorn's access log, one line per request (errors are logged either way).
    access_log: bool = False
    #: The experimenter's secret (`Authorization: Bearer <key>` or `X-API-Key`).
    experimenter_key: str = Field(DEFAULT_EXPERIMENTER_KEY, min_length=8)
    #: The simulator service (rollouts from a start, the live-driving WebSocket).
    simulator_url: str = "http://127.0.0.1:8010"
    #: The store and Redis. Left unset, they come from the settings every part shares
    #: (`INTERPRET_STORE_URL` / `INTERPRET_STORE_TOKEN`, `INTERPRET_JOBS_REDIS_URL`); set them
    #: here only to give the gateway addresses of its own.
    store_url: str | None = None
    #: The store's internal token, when the gateway's differs from `INTERPRET_STORE_TOKEN`.
    store_token: str | None = None
    #: Redis for job progress, when the gateway's differs from `INTERPRET_JOBS_REDIS_URL`.
    redis_url: str | None = None
    #: Connections the gateway keeps open to the store. The store answers a few requests at a
    #: time (one process, one database); more requests wait here, and a larger pool only costs
    #: the gateway time in bookkeeping on every request.
    store_connections: int = Field(16, ge=1, le=256)
    #: The track participants drive and test on (the study used one seen track).
    track_seed: int = Field(0, ge=0, le=2**31 - 1)
    #: Largest request body accepted, in bytes: the demonstration format's own cap (8 MiB).
    max_body_bytes: int = Field(MAX_NPZ_BYTES, ge=1024)
    #: Longest instruction, in characters (the study's instructions were one short sentence).
    max_instruction_chars: int = 300
    #: Seconds a checked participant token is trusted without asking the store again (0: ask
    #: every time). Joining again revokes the old token at once on this gateway, and on other
    #: replicas after at most this long.
    auth_cache_seconds: float = Field(30.0, ge=0.0, le=3600.0)
    #: Seconds an SSE stream stays open waiting for a job that does not finish.
    sse_max_seconds: float = 900.0

    @model_validator(mode="after")
    def _refuse_default_key_outside_development(self) -> GatewaySettings:
        if self.environment != "development" and self.experimenter_key == DEFAULT_EXPERIMENTER_KEY:
            raise ValueError(
                f"INTERPRET_GATEWAY_EXPERIMENTER_KEY is the development default but "
                f"INTERPRET_GATEWAY_ENVIRONMENT is {self.environment!r}: set a secret key "
                "(for example `python -c 'import secrets; print(secrets.token_urlsafe(32))'`)"
            )
        return self
