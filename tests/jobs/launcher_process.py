"""`interpret up` as a subprocess for the launcher tests, and a way to find what it left behind.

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
from tests.support.services import wait_for

MARKER = "INTERPRET_TEST_LAUNCHER_RUN"


@dataclass
class Up:
    """A running `interpret up`, its output file, its ports and its marker."""

    process: subprocess.Popen[bytes]
    out: Path
    ports: dict[str, int]
    marker: str

    def text(self) -> str:
        return self.out.read_text(errors="replace")

    def started(self) -> dict[str, int]:
        """Each child's latest pid, from the "started"/"restarted" lines."""
        return {name: int(pid) for name, pid in
                re.findall(r"(?:re)?started (\S+) \(pid (\d+)", self.text())}

    def wait_running(self, timeout_s: float = 180) -> None:
        wait_for(lambda: "Press Ctrl-C" in self.text() or self.process.poll() is not None,
                 timeout_s, "interpret up to report it is running", interval_s=0.5)
        assert self.process.poll() is None, self.text()

    def wait_output(self, pattern: str, timeout_s: float, interval_s: float = 0.2) -> re.Match[str]:
        found: list[re.Match[str]] = []

        def seen() -> bool:
            match = re.search(pattern, self.text())
            if match:
                found.append(match)
            return bool(match) or self.process.poll() is not None

        wait_for(seen, timeout_s, f"{pattern!r} in the launcher's output", interval_s)
        assert found, f"the launcher exited before printing {pattern!r}:\n{self.text()}"
        return found[0]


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
def interpret_up(tmp_path: Path, extra_env: dict[str, str] | None = None) -> Iterator[Up]:
    """Start `interpret up` on free ports with a dead Redis URL (so it starts its own Redis).

    On the way out, whatever the test did: SIGKILL the launcher's group and every process that
    carries this run's marker, with their groups.
    """
    *chosen, dead_redis_port = free_ports(4)
    ports = dict(zip(("gateway", "store", "simulator"), chosen, strict=True))
    marker = uuid.uuid4().hex
    env = {**os.environ, MARKER: marker,
           "INTERPRET_LAUNCHER_REDIS_URL": f"redis://127.0.0.1:{dead_redis_port}/0",
           "INTERPRET_LAUNCHER_GATEWAY_PORT": str(ports["gateway"]),
           "INTERPRET_LAUNCHER_STORE_PORT": str(ports["store"]),
           "INTERPRET_LAUNCHER_SIMULATOR_PORT": str(ports["simulator"]),
           "INTERPRET_LAUNCHER_START_TIMEOUT_S": "120", **(extra_env or {})}
    env.pop("REDIS_URL", None)
    out = tmp_path / "up.log"
    with open(out, "wb") as log:
        launcher = subprocess.Popen(
            [sys.executable, "-c", "from interpretrt.cli.main import main; main()", "up",
             "--data-dir", str(tmp_path / "data")],
            env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    up = Up(launcher, out, ports, marker)
    try:
        yield up
    finally:
        if launcher.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(launcher.pid, signal.SIGKILL)
            launcher.wait(10)
        for pid in marked(marker):
            for kill in (os.killpg, os.kill):
                with contextlib.suppress(ProcessLookupError, PermissionError):
                    kill(pid, signal.SIGKILL)
