"""A store, a simulator and a gateway as processes that a test kills and starts again: the
fault tests of live driving (`test_drive_durability.py`, `tests/web/test_drive_cut_off.py`)."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from interpretrt.store_api.client import StoreClient
from tests.gateway.conftest import STORE_TOKEN, System
from tests.support.services import Service

#: The sweep's grace and interval on the simulator under test: short, so the sweep test is quick.
GRACE_S, INTERVAL_S = 2.0, 0.5
#: How long to wait for something that takes well under a second on an idle machine.
WAIT_S = 60.0


class CrashSystem:
    """Store, simulator and a gateway that the tests kill and start again."""

    def __init__(self, tmp: Path) -> None:
        self.system = System(tmp)
        self.store_process = self.system.store()
        self.simulator_process = self.system.simulator()
        self.simulator_process.env.update({
            "INTERPRET_SIMULATOR_DELIVERY_GRACE_S": str(GRACE_S),
            "INTERPRET_SIMULATOR_DELIVERY_INTERVAL_S": str(INTERVAL_S),
            "INTERPRET_SIMULATOR_LOG_LEVEL": "info"})
        self.gateway_process: Service | None = None
        self.folder = tmp / "sim-demos"
        self.store = StoreClient(self.system.env["INTERPRET_STORE_URL"], STORE_TOKEN)

    def start(self) -> None:
        self.store_process.start()
        self.simulator_process.start()
        self.start_gateway()

    def start_gateway(self) -> None:
        self.gateway_process = self.system.gateway()
        self.gateway_process.start()

    def kill_gateway(self) -> None:
        assert self.gateway_process is not None
        kill(self.gateway_process)

    def kill_simulator(self) -> None:
        kill(self.simulator_process)

    def stop(self) -> None:
        self.store.close()
        for process in (self.gateway_process, self.simulator_process, self.store_process):
            if process is not None:
                process.stop()

    def files(self) -> list[str]:
        """What the simulator's folder holds (recordings and holds)."""
        return sorted(p.name for p in self.folder.glob("*")) if self.folder.exists() else []


def kill(service: Service) -> None:
    """SIGKILL that one process (no shutdown code runs) and reap it."""
    assert service.process is not None
    service.process.kill()
    service.process.wait(timeout=10)


def wait_for(what: str, probe: Callable[[], Any]) -> Any:
    """`probe()` once it is truthy; an AssertionError naming `what` after `WAIT_S`."""
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        found = probe()
        if found:
            return found
        time.sleep(0.1)
    raise AssertionError(f"{what}: not within {WAIT_S} s")
