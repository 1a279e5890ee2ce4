"""The gateway's configuration: one pydantic-settings class read from `INTERPRET_GATEWAY_*`.

It refuses to build outside development while the experimenter key is still the well-known
default, so a lab deployment cannot go live with a key that is printed in the docs.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field, SecretStr, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from interpretrt.demonstration import MAX_NPZ_BYTES

#: The experimenter key every development checkout shares; never valid outside development.
DEFAULT_EXPERIMENTER_KEY = "dev-experimenter-key"


class GatewaySettings(BaseSettings):
    """Where the gateway listens, whom it trusts and which services it talks to."""

    model_config = SettingsConfigDict(env_prefix="INTERPRET_GATEWAY_", env_file=".env",
                                      extra="ignore",
                                      hide_input_in_errors=True)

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
    experimenter_key: SecretStr = Field(DEFAULT_EXPERIMENTER_KEY, min_length=8,
                                        validate_default=True)
    #: The simulator service (rollouts from a start, the live-driving WebSocket).
    simulator_url: str = "http://127.0.0.1:8010"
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
    #: Test drives (`POST /rollouts`) one participant may have running at once; another one
    #: gets a 429 until the first has finished (a drive is seconds of simulator time).
    max_concurrent_test_drives: int = Field(1, ge=1, le=64)
    #: Live-driving sockets (`/drive`) one participant may have open at once; each holds a
    #: simulator environment. Another one is refused with close code 4429.
    max_live_drives: int = Field(2, ge=1, le=64)
    #: Demonstrations one participant may have stored (used or not: a participant never deletes
    #: one). An upload past it gets a 409. The study's participants gave a few dozen.
    max_demonstrations: int = Field(200, ge=1, le=1_000_000)
    #: Total npz bytes of one participant's stored demonstrations (a full 1000-step drive is
    #: about 1 MB). An upload that would pass it gets a 413.
    max_demonstration_bytes: int = Field(256 * 1024 * 1024, ge=1024)
    #: Whether live driving may open practice tracks (the practice page's random layouts) as
    #: well as the study's track. Practice drives are never stored as demonstrations.
    practice_tracks: bool = True
    #: Lowest practice track seed. The practice page draws 1000 + a random number below a
    #: million, so the default range is exactly what it opens.
    practice_track_seed_min: int = Field(1000, ge=0, le=2**31 - 1)
    #: Highest practice track seed (inclusive).
    practice_track_seed_max: int = Field(1_000_999, ge=0, le=2**31 - 1)

    def is_practice_track(self, seed: int) -> bool:
        """Whether live driving may open `seed` as a practice track."""
        return self.practice_tracks and self.practice_track_seed_min <= seed \
            <= self.practice_track_seed_max and seed != self.track_seed

    @model_validator(mode="after")
    def _practice_range_is_a_range(self) -> GatewaySettings:
        if self.practice_track_seed_min > self.practice_track_seed_max:
            raise ValueError(
                f"INTERPRET_GATEWAY_PRACTICE_TRACK_SEED_MIN ({self.practice_track_seed_min}) is "
                f"above INTERPRET_GATEWAY_PRACTICE_TRACK_SEED_MAX "
                f"({self.practice_track_seed_max}): give the lowest seed first, or set "
                "INTERPRET_GATEWAY_PRACTICE_TRACKS=false"
            )
        return self

    @model_validator(mode="after")
    def _refuse_default_key_outside_development(self) -> GatewaySettings:
        key = self.experimenter_key.get_secret_value()
        if self.environment != "development" and key == DEFAULT_EXPERIMENTER_KEY:
            raise ValueError(
                f"INTERPRET_GATEWAY_EXPERIMENTER_KEY is the development default but "
                f"INTERPRET_GATEWAY_ENVIRONMENT is {self.environment!r}: set a secret key "
                "(for example `python -c 'import secrets; print(secrets.token_urlsafe(32))'`)"
            )
        return self
