"""Configuration mistakes are said in sentences: refused settings, secrets, misspelt variables."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from interpretrt.launcher import health
from interpretrt.launcher.children import Child, ChildSpec
from interpretrt.launcher.settings_catalog import installed_parts
from interpretrt.settings_check import unknown_variables, warn_unknown_variables
from tests.support.services import Service

SECRET = "s3cret-token-that-must-not-leak"
INTERPRET = [str(Path(sys.executable).with_name("interpret"))]


def _clean_env(**extra: str) -> dict[str, str]:
    env = {name: value for name, value in os.environ.items() if not name.startswith("INTERPRET_")}
    return {**env, **extra}


def test_a_misspelt_variable_is_named_with_the_one_it_resembles() -> None:
    found = unknown_variables({"INTERPRET_GATEWAY_PORTT": "9000", "INTERPRET_GATEWAY_PORT": "1",
                               "INTERPRET_TEST_ANYTHING": "x", "INTERPRET_WORKER_QUEUE": "train",
                               "INTERPRET_NOTHING_LIKE_IT_AT_ALL": "1", "PATH": "/bin"})
    assert [(v.name, v.suggestion) for v in found] == [
        ("INTERPRET_GATEWAY_PORTT", "INTERPRET_GATEWAY_PORT"),
        ("INTERPRET_NOTHING_LIKE_IT_AT_ALL", None)]
    assert found[0].sentence() == ("INTERPRET_GATEWAY_PORTT is set but no part of InterPReT reads "
                                   "it (did you mean INTERPRET_GATEWAY_PORT?)")


def test_the_warning_goes_to_whoever_is_told(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("INTERPRET_JOBS_LEASE", "30")
    said: list[str] = []
    warn_unknown_variables(said.append)
    assert said == ["INTERPRET_JOBS_LEASE is set but no part of InterPReT reads it (did you mean "
                    "INTERPRET_JOBS_LEASE_S?)"]


def test_every_settings_class_keeps_values_out_of_its_errors() -> None:
    parts = installed_parts()
    assert len(parts) >= 8
    for _, path, cls in parts:
        assert cls.model_config.get("hide_input_in_errors") is True, path


def test_a_refused_jobs_setting_is_a_sentence_without_the_token() -> None:
    done = subprocess.run([*INTERPRET, "reconcile"], capture_output=True, text=True, timeout=120,
                          env=_clean_env(INTERPRET_STORE_TOKEN=SECRET,
                                         INTERPRET_JOBS_LEASE_S="99999"))
    assert done.returncode == 2, done.stderr
    assert "The JobsSettings configuration was refused:" in done.stderr
    assert "must be longer than INTERPRET_JOBS_LEASE_S" in done.stderr
    assert "Traceback" not in done.stderr
    assert SECRET[:8] not in done.stdout + done.stderr


def test_the_store_refuses_the_development_token_in_production_with_a_sentence(
        tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "-m", "interpretrt.store"], capture_output=True,
                          text=True, timeout=120, cwd=tmp_path,
                          env=_clean_env(INTERPRET_STORE_ENVIRONMENT="production",
                                         INTERPRET_DATABASE_URL=f"sqlite:///{tmp_path}/s.db"))
    assert done.returncode == 2, done.stderr
    assert "INTERPRET_STORE_TOKEN is the development default" in done.stderr
    assert "Traceback" not in done.stderr
    assert not (tmp_path / "s.db").exists()  # refused before touching the database


def test_a_field_error_names_the_variable() -> None:
    done = subprocess.run([*INTERPRET, "reconcile"], capture_output=True, text=True, timeout=120,
                          env=_clean_env(INTERPRET_JOBS_MAX_ATTEMPTS="zero"))
    assert done.returncode == 2, done.stderr
    assert "  INTERPRET_JOBS_MAX_ATTEMPTS: Input should be a valid integer" in done.stderr


def test_version() -> None:
    from importlib.metadata import version

    done = subprocess.run([*INTERPRET, "--version"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == f"interpret {version('interpret-rt')}"


@pytest.mark.parametrize("argv, option", [
    (["train", "--model", "bogus"], "--model"),
    (["evaluate", "expert", "--profile", "huge"], "--profile"),
    (["restructure", "--variant", "policy", "go fast"], "--variant"),
    (["worker", "--queue", "everything"], "--queue"),
])
def test_a_choice_outside_its_values_is_refused_before_any_work(argv: list[str],
                                                                option: str) -> None:
    done = subprocess.run([*INTERPRET, *argv], capture_output=True, text=True, timeout=60,
                          env=_clean_env(COLUMNS="200"))
    assert done.returncode == 2
    assert f"Invalid value for '{option}'" in done.stderr
    assert "demonstration" not in done.stdout  # nothing was driven or trained


def test_a_slow_start_is_said_while_the_launcher_waits(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(health, "REPORT_EVERY_S", 0.3)
    child = Child(ChildSpec("sleeper", [sys.executable, "-c", "import time; time.sleep(30)"]),
                  tmp_path)
    said: list[str] = []
    ready = threading.Event()
    threading.Timer(1.0, ready.set).start()
    try:
        health.wait_until(ready.is_set, child, 60, "being ready", say=said.append)
    finally:
        child.stop(5)
    assert said and all(line.startswith("still waiting for sleeper to get to being ready (")
                        and line.endswith(" of 60 s)") for line in said)


def test_every_setting_says_what_it_is_for() -> None:
    from interpretrt.launcher.settings_catalog import settings_of

    # The page's opening paragraph explains these by their names.
    generic = ("_HOST", "_PORT", "_LOG_LEVEL", "_ENVIRONMENT", "_URL", "_TOKEN")
    silent = [setting.names[0] for _, _, cls in installed_parts() for setting in settings_of(cls)
              if not setting.meaning and not setting.names[0].endswith(generic)]
    assert not silent, f"give these a `#:` comment or a docstring: {silent}"


def test_the_launcher_and_the_compose_file_set_only_variables_that_are_read(
        tmp_path: Path) -> None:
    from interpretrt.launcher.settings import LauncherSettings
    from interpretrt.launcher.stack import _environment
    from tests.deploy.compose_file import COMPOSE

    launched = _environment(LauncherSettings(), "redis://127.0.0.1:6379/0", tmp_path)
    composed = {line.split(":", 1)[0].strip(): "" for line in COMPOSE.read_text().splitlines()
                if line.strip().startswith("INTERPRET_")}
    assert unknown_variables(launched) == []
    assert unknown_variables(composed) == []


def test_secrets_never_show_in_a_settings_objects_text() -> None:
    from interpretrt.gateway.settings import GatewaySettings
    from interpretrt.jobs.settings import JobsSettings
    from interpretrt.launcher.settings import LauncherSettings
    from interpretrt.restructurer.settings import LLMSettings
    from interpretrt.store.settings import StoreSettings
    from interpretrt.store_api.client import StoreClientSettings

    shown = [StoreSettings(token=SECRET), StoreClientSettings(token=SECRET),
             GatewaySettings(experimenter_key=SECRET), JobsSettings(),
             LauncherSettings(store_token=SECRET),
             LLMSettings(api_key=SECRET)]
    for settings in shown:
        assert SECRET not in repr(settings) and SECRET not in str(settings.model_dump())
    assert StoreSettings(token=SECRET).token.get_secret_value() == SECRET


def test_the_gateway_command_serves_on_the_host_and_port_it_is_given(tmp_path: Path) -> None:
    from interpretrt.launcher.ports import free_port

    port = free_port("127.0.0.1")
    gateway = Service("gateway", [*INTERPRET, "gateway", "--host", "127.0.0.1", "--port",
                                  str(port)], {}, tmp_path, port=port, clean_env=True,
                      cwd=tmp_path)
    with gateway:  # answers /health on that port, or fails naming it with the log's tail
        assert gateway.healthy()


def test_an_old_name_of_the_store_address_says_which_variable_replaced_it() -> None:
    from interpretrt.settings_check import unknown_variables

    found = unknown_variables({"INTERPRET_JOBS_STORE_URL": "http://store:8001",
                               "INTERPRET_GATEWAY_STORE_TOKEN": "x", "INTERPRET_STORE_URL": "y"})
    assert [v.sentence() for v in found] == [
        "INTERPRET_GATEWAY_STORE_TOKEN is no longer read: set INTERPRET_STORE_TOKEN instead "
        "(every part of InterPReT reads that one)",
        "INTERPRET_JOBS_STORE_URL is no longer read: set INTERPRET_STORE_URL instead (every "
        "part of InterPReT reads that one)"]
