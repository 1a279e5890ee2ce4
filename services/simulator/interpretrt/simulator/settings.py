"""Settings of the simulator service, read from `INTERPRET_SIMULATOR_...` variables (or `.env`)."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class SimulatorSettings(BaseSettings):
    """Where the service listens, where demonstrations go, and how much work one request may ask."""

    model_config = SettingsConfigDict(env_prefix="INTERPRET_SIMULATOR_", env_file=".env",
                                      extra="ignore")

    host: str = Field("127.0.0.1", description="Address uvicorn binds to.")
    port: int = Field(8010, ge=0, le=65535, description="Port uvicorn listens on.")
    demonstrations_dir: Path = Field(
        Path("var/demonstrations"),
        description="Folder the default sink writes demonstration npz files into.",
    )
    evaluation_processes: int = Field(
        2, ge=1, le=64, description="Worker processes of one evaluation (one per core)."
    )
    log_level: str = Field("info", description="uvicorn's log level.")
