"""Waiting until a started child is ready: its health route answers, or its worker pings back."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import httpx

from interpretrt.launcher.children import Child


class StartFailed(RuntimeError):
    """A child exited or did not become ready in time; the message carries its log's tail."""


class StartCancelled(Exception):
    """Ctrl-C or SIGTERM arrived while the system was still starting."""


#: Seconds between two "still waiting" lines while a child starts.
REPORT_EVERY_S = 15.0


def wait_until(ready: Callable[[], bool], child: Child, timeout_s: float, what: str,
               cancel: threading.Event | None = None,
               say: Callable[[str], object] | None = None) -> None:
    """Poll `ready` until it is true; fail early if the child exits or `cancel` is set.

    A slow start is said (`say`, every `REPORT_EVERY_S`), so that a person watching a busy
    machine sees the launcher waiting rather than hanging."""
    started = time.monotonic()
    deadline = started + timeout_s
    next_report = started + REPORT_EVERY_S
    while time.monotonic() < deadline:
        if say is not None and time.monotonic() >= next_report:
            say(f"still waiting for {child.spec.name} to get to {what} "
                f"({time.monotonic() - started:.0f} s of {timeout_s:.0f} s)")
            next_report += REPORT_EVERY_S
        if cancel is not None and cancel.is_set():
            raise StartCancelled(f"stopped while waiting for {child.spec.name} to get to {what}")
        if not child.running():
            raise StartFailed(f"{child.spec.name} exited with code {child.process.returncode} "
                              f"before {what}; its log ({child.log_path}) ends:\n"
                              f"{child.log_tail()}")
        if ready():
            return
        time.sleep(0.2)
    raise StartFailed(f"{child.spec.name} did not get to {what} within {timeout_s:.0f} s; "
                      f"its log ({child.log_path}) ends:\n{child.log_tail()}")


def http_ok(url: str) -> Callable[[], bool]:
    """A readiness check: GET `url` answers 2xx."""
    def check() -> bool:
        try:
            return httpx.get(url, timeout=1.0).is_success
        except httpx.HTTPError:
            return False
    return check
