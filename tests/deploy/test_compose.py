"""docker-compose.yml against the Compose specification and against what the system needs."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.deploy.compose_file import (
    BUILT,
    COMPOSE,
    ROOT,
    WORKERS,
    compose,
    env_example,
    interpolated_variables,
)


def test_the_compose_file_validates_against_the_compose_specification() -> None:
    # The venv's bin/ is not on PATH when pytest runs as .venv/bin/pytest (make test).
    beside_python = Path(sys.executable).with_name("check-jsonschema")
    binary = str(beside_python) if beside_python.exists() else shutil.which("check-jsonschema")
    assert binary, "check-jsonschema is a dev dependency: pip install -e '.[dev]'"
    result = subprocess.run([binary, "--builtin-schema", "vendor.compose-spec", str(COMPOSE)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr


def test_every_part_of_the_system_is_a_service() -> None:
    services = compose()["services"]
    assert set(services) >= {"redis", "postgres", "store", "gateway", "simulator",
                             "restructurer", "trainer", "evaluator", "reconciler", "flower"}
    for name, service in services.items():
        assert "image" in service or "build" in service, f"{name} has neither image nor build"


def test_built_services_use_their_dockerfiles() -> None:
    services = compose()["services"]
    for name, dockerfile in BUILT.items():
        build = services[name]["build"]
        assert build["context"] == "." and build["dockerfile"] == dockerfile, name
        assert (ROOT / dockerfile).is_file(), f"{dockerfile} is missing"


def test_every_service_has_a_healthcheck_and_waits_for_healthy_dependencies() -> None:
    services = compose()["services"]
    for name, service in services.items():
        assert service.get("healthcheck", {}).get("test"), f"{name} has no healthcheck"
        for dependency, rule in (service.get("depends_on") or {}).items():
            assert dependency in services, f"{name} depends on unknown {dependency}"
            assert rule == {"condition": "service_healthy"}, f"{name} -> {dependency}: {rule}"
    expect = {"store": {"postgres"}, "gateway": {"redis", "store", "simulator"},
              **{worker: {"redis", "store"} for worker in (*WORKERS, "reconciler")}}
    for name, needed in expect.items():
        assert set(services[name]["depends_on"]) >= needed, name


def test_workers_listen_on_their_queue_and_reach_redis_and_the_store() -> None:
    services = compose()["services"]
    for name, queue in WORKERS.items():
        env = services[name]["environment"]
        assert env["INTERPRET_WORKER_QUEUE"] == queue
        assert env["INTERPRET_JOBS_REDIS_URL"].startswith("redis://redis:6379")
        assert env["INTERPRET_JOBS_STORE_URL"] == "http://store:8001"
        assert "INTERPRET_STORE_TOKEN" in env["INTERPRET_JOBS_STORE_TOKEN"]
    gateway = services["gateway"]["environment"]
    assert gateway["INTERPRET_GATEWAY_STORE_URL"] == "http://store:8001"
    assert gateway["INTERPRET_JOBS_REDIS_URL"] == gateway["INTERPRET_GATEWAY_REDIS_URL"]
    assert services["store"]["environment"]["INTERPRET_DATABASE_URL"].startswith(
        "postgresql+psycopg://")


def test_production_services_refuse_development_secrets() -> None:
    services = compose()["services"]
    for name, setting in (("store", "INTERPRET_STORE_ENVIRONMENT"),
                          ("gateway", "INTERPRET_GATEWAY_ENVIRONMENT")):
        assert services[name]["environment"][setting] == "production"
    text = COMPOSE.read_text()
    for secret in ("INTERPRET_STORE_TOKEN", "INTERPRET_GATEWAY_EXPERIMENTER_KEY",
                   "POSTGRES_PASSWORD"):
        assert f"${{{secret}:?" in text, f"{secret} must be required, not defaulted"
    assert "dev-store-token" not in text and "dev-experimenter-key" not in text


def test_every_variable_the_compose_file_reads_is_in_the_env_example() -> None:
    documented = env_example()
    missing = interpolated_variables(COMPOSE.read_text()) - set(documented)
    assert not missing, f"add {sorted(missing)} to deploy/.env.example"
    for secret in ("INTERPRET_STORE_TOKEN", "INTERPRET_GATEWAY_EXPERIMENTER_KEY",
                   "POSTGRES_PASSWORD"):
        assert documented[secret] == "", f"{secret} must be left for the lab to set"


@pytest.mark.parametrize("dockerfile", sorted(set(BUILT.values())))
def test_dockerfiles_pin_python_and_keep_torch_on_the_cpu_build(dockerfile: str) -> None:
    text = (ROOT / dockerfile).read_text()
    assert text.count("FROM python:3.11-slim") == 1
    assert "HEALTHCHECK" in text
    for line in text.splitlines():
        if line.lstrip().startswith("RUN") and "pip install" in line:
            assert "-c constraints.txt" in line, f"{dockerfile}: {line.strip()}"
            if "torch" in line:
                assert "torch==2.13.0" in line, f"{dockerfile}: an unpinned torch"


@pytest.mark.parametrize("dockerfile", ["services/gateway/Dockerfile",
                                        "services/restructurer/Dockerfile",
                                        "services/trainer/Dockerfile"])
def test_our_images_install_the_project_editable_with_cpu_torch(dockerfile: str) -> None:
    text = (ROOT / dockerfile).read_text()
    assert "pip install -c constraints.txt -e ." in text
    assert ("torch==2.13.0 --index-url https://download.pytorch.org/whl/cpu" in text)
    assert text.index("download.pytorch.org") < text.index("pip install -c constraints.txt -e .")
