"""Fixtures of the simulator tests: the service as a real uvicorn process on a free port."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

from tests.simulator.policies import small_mlp_artifact
from tests.support.services import Service


@dataclass(frozen=True)
class RunningSimulator:
    base_url: str
    ws_url: str
    demonstrations_dir: Path
    #: The folder of its log (a failed test's report shows the log's tail).
    tmp: Path


def simulator_service(tmp: Path, env: dict[str, str] | None = None) -> Service:
    """The simulator on a free port, its recordings and log in `tmp` (started by `with`)."""
    service = Service("simulator", ["-m", "interpretrt.simulator"], {}, tmp)
    (tmp / "demonstrations").mkdir(parents=True, exist_ok=True)
    service.env.update({
        "INTERPRET_SIMULATOR_HOST": "127.0.0.1",
        "INTERPRET_SIMULATOR_PORT": str(service.port),
        "INTERPRET_SIMULATOR_DEMONSTRATIONS_DIR": str(tmp / "demonstrations"),
        "INTERPRET_SIMULATOR_EVALUATION_PROCESSES": "2",
        "INTERPRET_SIMULATOR_LOG_LEVEL": "warning",
        **(env or {}),
    })
    return service


@pytest.fixture(scope="session")
def simulator(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningSimulator]:
    tmp = tmp_path_factory.mktemp("simulator")
    with simulator_service(tmp) as service:
        yield RunningSimulator(service.url, f"ws://127.0.0.1:{service.port}/v1/drive",
                               tmp / "demonstrations", tmp)


@pytest.fixture(scope="session")
def mlp_artifact() -> bytes:
    return small_mlp_artifact()
