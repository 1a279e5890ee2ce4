"""`interpret up` as a `tests.support.services.Service` for the launcher tests, and a way to find
what it left behind.

Every run carries a marker variable of its own that each child inherits (children get the
launcher's environment), so a test finds *every* process of that run in `/proc`, including one
the launcher had started but not yet printed, and cleans up exactly those, never anything else.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from interpretrt.launcher.ports import free_ports
from tests.support.services import Service

MARKER = "INTERPRET_TEST_LAUNCHER_RUN"


@dataclass
class Up:
    """A running `interpret up` (its `Service`: process, log), its ports and its marker."""

    service: Service
    ports: dict[str, int]
    marker: str

    @property
    def process(self) -> subprocess.Popen[bytes]:
        assert self.service.process is not None, "interpret up was not started"
        return self.service.process

    @property
    def out(self) -> Path:
        return self.service.log_path

    def text(self) -> str:
        return self.service.log()

    def started(self) -> dict[str, int]:
        """Each child's latest pid, from the "started"/"restarted" lines."""
        return {name: int(pid) for name, pid in
                re.findall(r"(?:re)?started (\S+) \(pid (\d+)", self.text())}

    def wait_running(self, timeout_s: float = 180) -> None:
        self.service.wait_log("Press Ctrl-C", timeout_s, interval_s=0.5)
        assert self.service.alive(), f"interpret up exited once running:\n{self.text()}"

    def wait_output(self, pattern: str, timeout_s: float, interval_s: float = 0.2) -> re.Match[str]:
        return self.service.wait_log(pattern, timeout_s, interval_s)


def _state(pid: int) -> tuple[str, int] | None:
    """A live (non-zombie) process's state and process group, or None."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return None if fields[0] in "ZX" else (fields[0], int(fields[2]))


def alive(pid: int) -> bool:
    return _state(pid) is not None


def group_members(pgid: int) -> list[int]:
    """Live processes of one process group (zombies waiting for a reaper do not count)."""
    members = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit() and (state := _state(int(entry.name))) and state[1] == pgid:
            members.append(int(entry.name))
    return members


def marked(marker: str) -> list[int]:
    """Live processes whose environment carries this run's marker."""
    needle = f"{MARKER}={marker}".encode()
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            environ = (entry / "environ").read_bytes()
        except OSError:
            continue
        if needle in environ.split(b"\0") and alive(int(entry.name)):
            pids.append(int(entry.name))
    return pids


@contextmanager
def interpret_up(tmp_path: Path, extra_env: dict[str, str] | None = None,
                 args: tuple[str, ...] = ()) -> Iterator[Up]:
    """Start `interpret up` (with `args`) on free ports with a dead Redis URL (so it starts its
    own Redis); its output is `tmp_path/up.log`.

    On the way out, whatever the test did: SIGKILL the launcher's group and every process that
    carries this run's marker, with their groups.
    """
    *chosen, dead_redis_port = free_ports(4)
    ports = dict(zip(("gateway", "store", "simulator"), chosen, strict=True))
    marker = uuid.uuid4().hex
    env = {MARKER: marker,
           "INTERPRET_LAUNCHER_REDIS_URL": f"redis://127.0.0.1:{dead_redis_port}/0",
           "INTERPRET_LAUNCHER_GATEWAY_PORT": str(ports["gateway"]),
           "INTERPRET_LAUNCHER_STORE_PORT": str(ports["store"]),
           "INTERPRET_LAUNCHER_SIMULATOR_PORT": str(ports["simulator"]),
           "INTERPRET_LAUNCHER_START_TIMEOUT_S": "120", **(extra_env or {})}
    argv = [sys.executable, "-c", "from interpretrt.cli.main import main; main()", "up",
            "--data-dir", str(tmp_path / "data"), *args]
    # No health route of its own ("Press Ctrl-C" in its log says it runs); the port is the
    # gateway's, where the stack answers.
    service = Service("up", argv, env, tmp_path, port=ports["gateway"], health_path="",
                      unset=("REDIS_URL",))
    up = Up(service.start(), ports, marker)
    try:
        yield up
    finally:
        if service.alive():
            service.kill_group(signal.SIGKILL)
            with contextlib.suppress(subprocess.TimeoutExpired):
                up.process.wait(10)
        for pid in marked(marker):
            for kill in (os.killpg, os.kill):
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    kill(pid, signal.SIGKILL)
