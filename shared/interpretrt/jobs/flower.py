"""`python -m interpretrt.jobs.flower`: Flower, the queue and worker monitor, never open to all.

Flower has no authentication unless it is given some, and whoever reaches it sees every task's
arguments and can revoke tasks or shut workers down. This entry point refuses to start, with one
sentence, unless `INTERPRET_FLOWER_BASIC_AUTH` is `user:password` with a password that is no
development default. It hands the pair to Flower through Flower's own `FLOWER_BASIC_AUTH`
variable, so it never shows in `ps`, and runs Flower on `INTERPRET_FLOWER_HOST`:`_PORT`
(loopback unless told otherwise) against the job system's Celery app, so Flower reads the broker
and key prefix the workers use (`INTERPRET_JOBS_REDIS_URL`, `INTERPRET_JOBS_KEY_PREFIX`).
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping

from pydantic import Field, SecretStr, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from interpretrt.settings_check import refusal_exits

#: Shortest password accepted: long enough that guessing it over HTTP is hopeless.
MIN_PASSWORD_LENGTH = 16
#: Passwords that appear in examples and development setups (compared in lower case).
DEVELOPMENT_PASSWORDS = frozenset({
    "admin", "administrator", "password", "passw0rd", "changeme", "change-me", "secret",
    "flower", "celery", "interpret", "interpretrt", "test", "testing", "dev", "development",
    "default", "letmein", "qwerty", "123456", "12345678", "1234567890123456", "pass",
})
#: The variable Flower reads its basic-auth list from (comma-separated `user:password` pairs).
FLOWER_BASIC_AUTH = "FLOWER_BASIC_AUTH"
PASSWORD_HINT = "make one with `python -c 'import secrets; print(secrets.token_urlsafe(24))'`"


class FlowerSettings(BaseSettings):
    """Flower's credentials and where it listens."""

    model_config = SettingsConfigDict(env_prefix="INTERPRET_FLOWER_", env_file=".env",
                                      extra="ignore", hide_input_in_errors=True)

    #: `user:password` Flower asks every browser and API client for; required, and the password
    #: must be at least 16 characters and no development default.
    basic_auth: SecretStr = SecretStr("")
    #: Address Flower listens on (0.0.0.0 inside a container whose port compose publishes).
    host: str = "127.0.0.1"
    #: Port Flower listens on.
    port: int = Field(5555, ge=1, le=65535)

    @model_validator(mode="after")
    def _refuse_missing_or_weak_credentials(self) -> FlowerSettings:
        problem = credentials_problem(self.basic_auth.get_secret_value())
        if problem is not None:
            raise ValueError(problem)
        return self


def credentials_problem(value: str) -> str | None:
    """Why `value` may not protect Flower, in a sentence; None when it may."""
    if not value:
        return ("INTERPRET_FLOWER_BASIC_AUTH is not set, and Flower would let anyone who reaches "
                f"it stop workers: set it to user:password ({PASSWORD_HINT})")
    user, colon, password = value.partition(":")
    if not colon or not user or not password:
        return "INTERPRET_FLOWER_BASIC_AUTH must be user:password, with neither part empty"
    if "," in value:
        return ("INTERPRET_FLOWER_BASIC_AUTH must be one user:password pair without a comma "
                "(Flower would split it into several)")
    if (password.lower() in DEVELOPMENT_PASSWORDS or password.lower() == user.lower()
            or len(password) < MIN_PASSWORD_LENGTH):
        return ("the password in INTERPRET_FLOWER_BASIC_AUTH is a development default or shorter "
                f"than {MIN_PASSWORD_LENGTH} characters: set a secret one ({PASSWORD_HINT})")
    return None


def flower_command(settings: FlowerSettings,
                   environ: Mapping[str, str]) -> tuple[list[str], dict[str, str]]:
    """The command line and environment that start Flower: the credentials only in the
    environment (a command line is visible to every user of the machine)."""
    argv = [sys.executable, "-m", "celery", "-A", "interpretrt.jobs.app:celery_app", "flower",
            f"--address={settings.host}", f"--port={settings.port}"]
    env = {name: value for name, value in environ.items()
           if name != "INTERPRET_FLOWER_BASIC_AUTH"}
    env[FLOWER_BASIC_AUTH] = settings.basic_auth.get_secret_value()
    return argv, env


def main() -> None:
    with refusal_exits():
        settings = FlowerSettings()
    argv, env = flower_command(settings, os.environ)
    # Flower takes this process's place (same pid: a container's signals reach it).
    os.execve(argv[0], argv, env)


if __name__ == "__main__":
    main()
