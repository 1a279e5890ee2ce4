"""A child process in its own process group, so that stopping it stops everything it started.

Each child runs in a new session: a Ctrl-C in the terminal reaches only the launcher, which then
stops the children in reverse start order with SIGTERM to the whole group (Celery's pool
processes, the store's uvicorn, a sandbox's fork server), and SIGKILL after a grace period.

A child dies with the launcher: on Linux it gets SIGTERM when the launcher dies, even by SIGKILL
(`prctl(PR_SET_PDEATHSIG)`). That signal fires when the *thread* that forked the child ends, so
it is only asked for when the child is started from the main thread; the watchdog
(`interpretrt.launcher.watchdog`) covers the rest: the whole group, and children started from
other threads.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO


@dataclass
class ChildSpec:
    """What to run: a name for messages, the argv, extra environment, where its log goes."""

    name: str
    argv: list[str]
    env: dict[str, str] = field(default_factory=dict)
    #: A URL answering 200 when the child is ready, or None (readiness checked otherwise).
    health_url: str | None = None
    #: The URL printed for people, if the child serves one.
    public_url: str | None = None


_PR_SET_PDEATHSIG = 1


def _die_with_parent() -> Callable[[], None] | None:
    """A `preexec_fn` asking for SIGTERM when this process dies, or None where none can be had.

    Everything it calls is looked up before the fork. If the launcher died between the fork and
    the `prctl`, the child's parent is already someone else: it exits at once instead.
    """
    if not sys.platform.startswith("linux") or threading.current_thread() is not (
            threading.main_thread()):
        return None
    prctl = ctypes.CDLL(None, use_errno=True).prctl
    parent = os.getpid()
    getppid, exit_now = os.getppid, os._exit

    def preexec() -> None:
        prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        if getppid() != parent:
            exit_now(1)
    return preexec


def describe_exit(returncode: int | None) -> str:
    """How a child ended, for people: "exit code 3" or "signal SIGKILL"."""
    if returncode is None:
        return "still running"
    if returncode < 0:
        try:
            return f"signal {signal.Signals(-returncode).name}"
        except ValueError:
            return f"signal {-returncode}"
    return f"exit code {returncode}"


class Child:
    """A started child: its process, its log file, and a clean way to stop it."""

    def __init__(self, spec: ChildSpec, log_dir: Path) -> None:
        self.spec = spec
        self.log_path = log_dir / f"{spec.name}.log"
        self._log: IO[bytes] = open(self.log_path, "ab")  # noqa: SIM115 (kept open while it runs)
        env = {**os.environ, **spec.env}
        self.started_at = time.monotonic()
        self.process = subprocess.Popen(spec.argv, env=env, stdout=self._log,
                                        stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                        start_new_session=True, preexec_fn=_die_with_parent())

    @property
    def pid(self) -> int:
        return self.process.pid

    def running(self) -> bool:
        return self.process.poll() is None

    def log_tail(self, lines: int = 20) -> str:
        """The last lines of the child's log, for an error message."""
        if not self._log.closed:
            self._log.flush()
        text = self.log_path.read_text(errors="replace").splitlines()
        return "\n".join(text[-lines:])

    def _signal_group(self, signum: int) -> None:
        # The group id is the child's pid (it leads its own session); gone is fine.
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.pid, signum)

    def stop(self, timeout_s: float) -> int | None:
        """SIGTERM the group, wait up to `timeout_s`, then SIGKILL it; returns the exit code.

        Stopping a stopped child again does nothing (its group id may belong to others by now).
        """
        if self._log.closed:
            return self.process.returncode
        if self.running():
            self._signal_group(signal.SIGTERM)
            deadline = time.monotonic() + timeout_s
            while self.running() and time.monotonic() < deadline:
                time.sleep(0.05)
        # Anything left in the group (a pool process, a sandbox child) goes with SIGKILL, even
        # when the leader already exited.
        self._signal_group(signal.SIGKILL)
        try:
            code = self.process.wait(timeout=5)
        except subprocess.TimeoutExpired:
            code = None
        self._log.close()
        return code
