"""`python -m interpretrt.jobs.flower`: Flower never starts without credentials, never with a weak
password, and once started against the real Redis it asks every request for the password."""

from __future__ import annotations

import os
import secrets
import subprocess
import sys
import uuid
from pathlib import Path

import httpx
import pytest

from interpretrt.jobs.flower import FLOWER_BASIC_AUTH, FlowerSettings, flower_command
from tests.support.services import Service

STRONG = f"watcher:{secrets.token_urlsafe(24)}"


def _start(env: dict[str, str], tmp_path: Path) -> subprocess.CompletedProcess[str]:
    clean = {name: value for name, value in os.environ.items()
             if not name.startswith(("INTERPRET_", "FLOWER_"))}
    return subprocess.run([sys.executable, "-m", "interpretrt.jobs.flower"], cwd=tmp_path,
                          env={**clean, **env}, capture_output=True, text=True, timeout=60)


def test_it_refuses_to_start_without_credentials(tmp_path: Path) -> None:
    done = _start({}, tmp_path)
    assert done.returncode == 2
    assert "INTERPRET_FLOWER_BASIC_AUTH is not set" in done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize("value", [
    "admin:admin", "flower:changeme", "admin:password", "watcher:short-password",
    "same-user-name-16:same-user-name-16", "watcher:CHANGEME",
])
def test_it_refuses_a_weak_or_development_password(value: str, tmp_path: Path) -> None:
    done = _start({"INTERPRET_FLOWER_BASIC_AUTH": value}, tmp_path)
    assert done.returncode == 2
    assert "development default or shorter than 16 characters" in done.stderr
    assert value not in done.stderr, "the refusal repeats the credentials"


@pytest.mark.parametrize("value", ["no-colon-at-all-here", ":" + "p" * 20, "watcher:",
                                   f"{STRONG},other:{secrets.token_urlsafe(24)}"])
def test_it_refuses_what_is_not_one_user_password_pair(value: str, tmp_path: Path) -> None:
    done = _start({"INTERPRET_FLOWER_BASIC_AUTH": value}, tmp_path)
    assert done.returncode == 2
    assert "INTERPRET_FLOWER_BASIC_AUTH must be" in done.stderr


def test_the_password_goes_to_flower_in_its_environment_not_on_the_command_line() -> None:
    settings = FlowerSettings(basic_auth=STRONG, host="127.0.0.1", port=5555)
    argv, env = flower_command(settings, {"INTERPRET_FLOWER_BASIC_AUTH": STRONG, "PATH": "/bin"})
    assert not [part for part in argv if STRONG.partition(":")[2] in part]
    assert "--address=127.0.0.1" in argv and "--port=5555" in argv
    assert env[FLOWER_BASIC_AUTH] == STRONG and "INTERPRET_FLOWER_BASIC_AUTH" not in env


def test_a_started_flower_answers_401_without_the_password_and_200_with_it(
        tmp_path: Path) -> None:
    env = {"INTERPRET_FLOWER_BASIC_AUTH": STRONG, "INTERPRET_FLOWER_HOST": "127.0.0.1",
           "INTERPRET_JOBS_REDIS_URL": "redis://127.0.0.1:6379/0",
           "INTERPRET_JOBS_KEY_PREFIX": f"test-flower-{uuid.uuid4().hex[:8]}:"}
    flower = Service("flower", ["-m", "interpretrt.jobs.flower"], env, tmp_path,
                     health_path="/healthcheck", clean_env=True)
    flower.env["INTERPRET_FLOWER_PORT"] = str(flower.port)
    with flower:
        user, _, password = STRONG.partition(":")
        for path in ("/", "/workers", "/api/workers", "/api/tasks"):
            assert httpx.get(flower.url + path).status_code == 401, path
            wrong = httpx.get(flower.url + path, auth=(user, password + "x"))
            assert wrong.status_code == 401, path
            assert httpx.get(flower.url + path, auth=(user, password)).status_code == 200, path
        # Flower took the entry point's place: its command line holds no password.
        assert flower.process is not None
        cmdline = Path(f"/proc/{flower.process.pid}/cmdline").read_bytes().decode()
        assert "flower" in cmdline and password not in cmdline
