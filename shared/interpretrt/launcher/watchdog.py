"""The watchdog: a small process that stops the launcher's children if the launcher dies.

The launcher starts it first, in a session of its own, and holds the only write end of the pipe
on its stdin. It writes `add <pgid>` for every child it starts and `remove <pgid>` for every child
it has stopped itself. When the pipe ends, the launcher has exited (however it died: SIGKILL
included): the watchdog sends SIGTERM to every process group still listed, waits up to its grace
period, then sends SIGKILL to whatever is left, and exits. This covers what `PR_SET_PDEATHSIG`
cannot: a child's own children (a worker's sandbox, uvicorn's processes), a program that resets
the setting, a child started from a thread other than the main one.

Run as `python -m interpretrt.launcher.watchdog GRACE_S`.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import IO


def _group_alive(pgid: int) -> bool:
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _signal_groups(pgids: set[int], signum: int) -> None:
    for pgid in pgids:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(pgid, signum)


def stop_groups(pgids: set[int], grace_s: float) -> None:
    """SIGTERM every group, wait up to `grace_s` for them to end, SIGKILL what is left."""
    _signal_groups(pgids, signal.SIGTERM)
    deadline = time.monotonic() + grace_s
    while time.monotonic() < deadline and any(_group_alive(pgid) for pgid in pgids):
        time.sleep(0.1)
    _signal_groups(pgids, signal.SIGKILL)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    grace_s = float(args[0]) if args else 5.0
    # A Ctrl-C or SIGTERM meant for the launcher is not for the watchdog: it ends with the pipe.
    for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, signal.SIG_IGN)
    pgids: set[int] = set()
    for line in sys.stdin:
        verb, _, value = line.strip().partition(" ")
        if verb == "add" and value.isdigit():
            pgids.add(int(value))
        elif verb == "remove" and value.isdigit():
            pgids.discard(int(value))
    if pgids:
        print(f"the launcher is gone: stopping process groups {sorted(pgids)}", flush=True)
        stop_groups(pgids, grace_s)
    return 0


class Watchdog:
    """The launcher's side: start the watchdog, tell it about children, close the pipe."""

    def __init__(self, log_path: Path, grace_s: float) -> None:
        self._log = open(log_path, "ab")  # noqa: SIM115 (kept open while it runs)
        self._grace_s = grace_s
        self._groups: set[int] = set()
        self._spawn()

    def _spawn(self) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-m", "interpretrt.launcher.watchdog", str(self._grace_s)],
            stdin=subprocess.PIPE, stdout=self._log, stderr=subprocess.STDOUT,
            start_new_session=True)
        assert self.process.stdin is not None
        self._pipe: IO[bytes] = self.process.stdin

    @property
    def pid(self) -> int:
        return self.process.pid

    def revive(self) -> bool:
        """Start the watchdog again if something killed it, telling it every group; True if so."""
        if self.process.poll() is None:
            return False
        with contextlib.suppress(BrokenPipeError, ValueError):
            self._pipe.close()
        self._spawn()
        for pgid in sorted(self._groups):
            self._send(f"add {pgid}")
        return True

    def _send(self, line: str) -> None:
        with contextlib.suppress(BrokenPipeError, ValueError):
            self._pipe.write(f"{line}\n".encode())
            self._pipe.flush()

    def add(self, pgid: int) -> None:
        self._groups.add(pgid)
        self._send(f"add {pgid}")

    def remove(self, pgid: int) -> None:
        self._groups.discard(pgid)
        self._send(f"remove {pgid}")

    def close(self, timeout_s: float = 5.0) -> None:
        """Close the pipe (every child already stopped): the watchdog exits with nothing to do."""
        with contextlib.suppress(BrokenPipeError, ValueError):
            self._pipe.close()
        try:
            self.process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(5)
        self._log.close()


if __name__ == "__main__":
    sys.exit(main())
