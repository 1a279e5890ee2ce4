"""Settings of the simulator service, read from `INTERPRET_SIMULATOR_...` variables (or `.env`)."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class SimulatorSettings(BaseSettings):
    """Where the service listens, where demonstrations go, and how much work one request may ask.

    The store it hands drives to when their gateway is gone is `INTERPRET_STORE_URL` /
    `INTERPRET_STORE_TOKEN` (`interpretrt.store_api.client.StoreClientSettings`)."""

    model_config = SettingsConfigDict(env_prefix="INTERPRET_SIMULATOR_", env_file=".env",
                                      extra="ignore",
                                      hide_input_in_errors=True)

    host: str = Field("127.0.0.1", description="Address uvicorn binds to.")
    port: int = Field(8010, ge=0, le=65535, description="Port uvicorn listens on.")
    demonstrations_dir: Path = Field(
        Path("var/demonstrations"),
        description="Folder live drives are recorded into (npz files). A participant's drive "
                    "stays only until the session store holds it.",
    )
    evaluation_processes: int = Field(
        2, ge=1, le=64, description="Worker processes of one evaluation (one per core)."
    )
    delivery_grace_s: float = Field(
        60.0, ge=0.0, le=86_400.0,
        description="Seconds a drive that belongs to a participant may wait on this simulator for "
                    "its gateway to store it before the simulator stores it itself.",
    )
    delivery_interval_s: float = Field(
        15.0, gt=0.0, le=3_600.0,
        description="Seconds between two sweeps that store such drives (and retry a store that "
                    "did not answer).",
    )
    log_level: str = Field("info", description="uvicorn's log level.")
