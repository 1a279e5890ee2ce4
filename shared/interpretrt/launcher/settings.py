"""The launcher's configuration, read from `INTERPRET_LAUNCHER_*` variables (or `.env`)."""

from __future__ import annotations

from pathlib import Path

from pydantic import AliasChoices, Field, SecretStr
from pydantic_settings import BaseSettings, SettingsConfigDict


class LauncherSettings(BaseSettings):
    """Where the local system keeps its data, which ports it uses, and which Redis it tries."""

    model_config = SettingsConfigDict(env_prefix="INTERPRET_LAUNCHER_", env_file=".env",
                                      extra="ignore", populate_by_name=True,
                                      hide_input_in_errors=True)

    #: The SQLite database, demonstrations, logs and a private Redis's files go here.
    data_dir: Path = Path("var")
    host: str = "127.0.0.1"
    gateway_port: int = Field(8000, ge=0, le=65535)
    store_port: int = Field(8001, ge=0, le=65535)
    simulator_port: int = Field(8010, ge=0, le=65535)
    #: The Redis to use if it answers; otherwise the launcher starts its own redis-server on a
    #: free port. `REDIS_URL` is read too, as many hosting setups export that name.
    redis_url: str = Field("redis://127.0.0.1:6379/0",
                           validation_alias=AliasChoices("INTERPRET_LAUNCHER_REDIS_URL",
                                                         "REDIS_URL"))
    #: Token between the services and the store (a local system keeps the development one).
    store_token: SecretStr = SecretStr("dev-store-token")
    #: Seconds to wait for each service's health route before giving up. A child that exits
    #: fails at once; a live one may be slow: on a loaded 2-core machine the system took about
    #: two minutes to come up (90 s was too short), and the launcher says it is still waiting.
    start_timeout_s: float = Field(300.0, gt=0)
    #: Seconds a child has to exit after SIGTERM before it is killed.
    stop_timeout_s: float = Field(15.0, gt=0)
    #: Workers started per queue.
    workers_per_queue: int = Field(1, ge=1, le=16)
    #: Restructure jobs one restructure worker runs at once, in threads. A restructure mostly
    #: waits on the LLM (minutes per call with a real one), so one worker holds many calls; the
    #: train and evaluate workers keep one job at a time, since their jobs use a core each.
    restructure_concurrency: int = Field(16, ge=1, le=64)
    #: Run the reconciler loop inside the launcher.
    reconciler: bool = True
    #: Start the gateway when it is installed (false: store, simulator and workers only).
    gateway: bool = True
    #: Seconds before a crashed child is started again the first time; doubles per crash.
    restart_initial_s: float = Field(1.0, gt=0)
    #: The longest wait between two restarts of a crashing child.
    restart_max_s: float = Field(30.0, gt=0)
    #: A child that stayed up this long has its backoff reset to `restart_initial_s`.
    restart_reset_after_s: float = Field(60.0, gt=0)
    #: This many crashes within `failing_window_s` report a child as failing (still restarted,
    #: every `restart_max_s`).
    failing_crashes: int = Field(5, ge=1)
    #: The window, in seconds, in which `failing_crashes` crashes make a child failing.
    failing_window_s: float = Field(120.0, gt=0)
    #: Seconds the watchdog gives the children SIGTERM before SIGKILL if the launcher dies.
    orphan_grace_s: float = Field(5.0, gt=0)
