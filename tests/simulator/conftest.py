"""Fixtures of the simulator tests: the service as a real uvicorn process on a free port."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import httpx
import pytest

from interpretrt.launcher.ports import free_port
from tests.simulator.policies import small_mlp_artifact


@dataclass(frozen=True)
class RunningSimulator:
    base_url: str
    ws_url: str
    demonstrations_dir: Path
    process: subprocess.Popen[bytes]


def _wait_healthy(base_url: str, process: subprocess.Popen[bytes], timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"the simulator exited with code {process.returncode}")
        try:
            if httpx.get(f"{base_url}/health", timeout=1.0).status_code == 200:
                return
        except httpx.TransportError:
            pass
        time.sleep(0.1)
    raise RuntimeError(f"the simulator did not answer /health within {timeout} s")


@pytest.fixture(scope="session")
def simulator(tmp_path_factory: pytest.TempPathFactory) -> Iterator[RunningSimulator]:
    port = free_port()
    demonstrations = tmp_path_factory.mktemp("demonstrations")
    log = (tmp_path_factory.mktemp("logs") / "simulator.log").open("wb")
    env = {
        **os.environ,
        "INTERPRET_SIMULATOR_HOST": "127.0.0.1",
        "INTERPRET_SIMULATOR_PORT": str(port),
        "INTERPRET_SIMULATOR_DEMONSTRATIONS_DIR": str(demonstrations),
        "INTERPRET_SIMULATOR_EVALUATION_PROCESSES": "2",
        "INTERPRET_SIMULATOR_LOG_LEVEL": "warning",
    }
    process = subprocess.Popen([sys.executable, "-m", "interpretrt.simulator"], env=env,
                               stdout=log, stderr=subprocess.STDOUT)
    base_url = f"http://127.0.0.1:{port}"
    try:
        _wait_healthy(base_url, process, timeout=60.0)
        yield RunningSimulator(base_url, f"ws://127.0.0.1:{port}/v1/drive", demonstrations,
                               process)
    finally:
        process.terminate()
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()
        log.close()


@pytest.fixture(scope="session")
def mlp_artifact() -> bytes:
    return small_mlp_artifact()
