"""Fixtures of the gateway tests: the real store, gateway (and, when asked, simulator and
workers) as processes on free loopback ports, and participants made through the public API.

Everything shares the machine's Redis under a key prefix of its own, and a SQLite store in a
temporary folder, so test runs (and other helpers' tests) never see each other's data.
"""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from interpretrt.launcher.ports import free_ports
from tests.support.services import Service

EXPERIMENTER_KEY = "test-experimenter-key-0123456789"
STORE_TOKEN = "test-store-token-0123456789"
#: Small enough that the oversized-upload tests stay cheap, large enough for real demonstrations.
MAX_BODY_BYTES = 1_000_000


class System:
    """Addresses of the running services and the environment they were started with.

    `gateway_env` adds gateway settings (a stack with small limits, say); `database_url`
    replaces the SQLite file in `tmp` (a PostgreSQL database of `tests.store.databases`).
    """

    def __init__(self, tmp: Path, gateway_env: dict[str, str] | None = None,
                 database_url: str | None = None) -> None:
        self.tmp = tmp
        self.gateway_env = gateway_env or {}
        self.database_url = database_url or f"sqlite:///{tmp / 'store.db'}"
        self.store_port, self.gateway_port, self.simulator_port = free_ports(3)
        self.prefix = f"test-gateway-{uuid.uuid4().hex[:8]}:"
        self.env = {
            "INTERPRET_STORE_URL": f"http://127.0.0.1:{self.store_port}",
            "INTERPRET_STORE_TOKEN": STORE_TOKEN,
            "INTERPRET_JOBS_REDIS_URL": "redis://127.0.0.1:6379/0",
            "INTERPRET_JOBS_KEY_PREFIX": self.prefix,
            "INTERPRET_JOBS_TRAIN_BATCHES": "20",
            "INTERPRET_JOBS_ROLLOUT_MAX_STEPS": "200",
            "INTERPRET_JOBS_SIMULATOR_URL": "",
        }
        self.gateway_url = f"http://127.0.0.1:{self.gateway_port}"
        self.simulator_url = f"http://127.0.0.1:{self.simulator_port}"

    def store(self) -> Service:
        env = {**self.env, "INTERPRET_STORE_PORT": str(self.store_port),
               "INTERPRET_DATABASE_URL": self.database_url}
        return Service("store", ["-m", "interpretrt.store"], env, self.tmp, port=self.store_port)

    def gateway(self) -> Service:
        env = {**self.env, "INTERPRET_GATEWAY_PORT": str(self.gateway_port),
               "INTERPRET_GATEWAY_EXPERIMENTER_KEY": EXPERIMENTER_KEY,
               "INTERPRET_GATEWAY_SIMULATOR_URL": self.simulator_url,
               "INTERPRET_GATEWAY_MAX_BODY_BYTES": str(MAX_BODY_BYTES),
               "INTERPRET_GATEWAY_LOG_LEVEL": "warning", **self.gateway_env}
        return Service("gateway", ["-m", "interpretrt.gateway"], env, self.tmp,
                       port=self.gateway_port)

    def simulator(self) -> Service:
        env = {**self.env, "INTERPRET_SIMULATOR_PORT": str(self.simulator_port),
               "INTERPRET_SIMULATOR_DEMONSTRATIONS_DIR": str(self.tmp / "sim-demos"),
               "INTERPRET_SIMULATOR_EVALUATION_PROCESSES": "1",
               "INTERPRET_SIMULATOR_LOG_LEVEL": "warning"}
        return Service("simulator", ["-m", "interpretrt.simulator"], env, self.tmp,
                       port=self.simulator_port)


@pytest.fixture(scope="session")
def system(tmp_path_factory: pytest.TempPathFactory) -> Iterator[System]:
    """The store and the gateway, running; the simulator starts on demand (`simulator`)."""
    system = System(tmp_path_factory.mktemp("gateway-system"))
    with system.store(), system.gateway():
        yield system


@pytest.fixture(scope="session")
def simulator(system: System) -> Iterator[str]:
    with system.simulator() as process:
        yield process.url


@pytest.fixture(scope="session")
def workers(system: System) -> Iterator[Service]:
    """One Celery worker on every queue (solo pool: one process, one job at a time)."""
    argv = ["-m", "celery", "-A", "interpretrt.jobs.app:celery_app", "worker",
            "-Q", "restructure,train,evaluate", "-n", f"gateway-tests-{uuid.uuid4().hex[:6]}@%h",
            "--pool", "solo", "--loglevel", "WARNING", "--without-gossip", "--without-mingle"]
    with Service("worker", argv, system.env, system.tmp, health_path="") as process:
        yield process


@pytest.fixture(scope="session")
def experimenter(system: System) -> Iterator[httpx.Client]:
    headers = {"Authorization": f"Bearer {EXPERIMENTER_KEY}"}
    with httpx.Client(base_url=system.gateway_url + "/api/v1", headers=headers,
                      timeout=30.0) as client:
        yield client


@pytest.fixture(scope="session")
def study_id(experimenter: httpx.Client) -> int:
    response = experimenter.post("/studies", json={"name": f"gateway-tests-{uuid.uuid4().hex}"})
    assert response.status_code == 201, response.text
    return int(response.json()["id"])


class ParticipantFactory:
    """Makes participants through the API: enrol (experimenter), then join (participant)."""

    def __init__(self, system: System, experimenter: httpx.Client, study_id: int) -> None:
        self.system = system
        self.experimenter = experimenter
        self.study_id = study_id
        self.clients: list[httpx.Client] = []

    def __call__(self, condition: str = "interpret") -> httpx.Client:
        enrolled = self.experimenter.post(f"/studies/{self.study_id}/participants",
                                          json={"condition": condition})
        assert enrolled.status_code == 201, enrolled.text
        joined = httpx.post(self.system.gateway_url + "/api/v1/join",
                            json={"join_code": enrolled.json()["join_code"]})
        assert joined.status_code == 200, joined.text
        body = joined.json()
        client = httpx.Client(base_url=self.system.gateway_url + "/api/v1", timeout=60.0,
                              headers={"Authorization": f"Bearer {body['token']}"})
        client.participant_id = body["participant_id"]  # type: ignore[attr-defined]
        client.token = body["token"]  # type: ignore[attr-defined]
        self.clients.append(client)
        return client

    def close(self) -> None:
        for client in self.clients:
            client.close()


@pytest.fixture(scope="session")
def participants(system: System, experimenter: httpx.Client,
                 study_id: int) -> Iterator[ParticipantFactory]:
    factory = ParticipantFactory(system, experimenter, study_id)
    yield factory
    factory.close()
