"""The system a simulated study runs against: one given by its URL, or a whole local one started
here through the launcher (as `interpret demo` does) and stopped at the end.

A system started here lives in a temporary data folder (SQLite store, demonstrations, logs), on
free ports, with a Redis key prefix of its own, so it never mixes with another system's workers on
the same Redis, and with `workers_per_queue` Celery workers on each queue.
"""

from __future__ import annotations

import os
import tempfile
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import httpx

#: The gateway's development key: what a system started here accepts.
DEVELOPMENT_KEY = "dev-experimenter-key"

Say = Callable[[str], None]


class SystemUnavailable(RuntimeError):
    """No gateway answers at the URL given."""


def gateway_answers(url: str) -> bool:
    try:
        return httpx.get(url.rstrip("/") + "/health", timeout=5.0).status_code == 200
    except httpx.TransportError:
        return False


@contextmanager
def given_system(url: str) -> Iterator[str]:
    """A running system's gateway URL, after checking that it answers."""
    if not gateway_answers(url):
        raise SystemUnavailable(f"no gateway answers at {url}/health: start one with "
                                "`interpret up`, or leave out --gateway-url to start one here")
    yield url.rstrip("/")


@contextmanager
def started_system(workers_per_queue: int, say: Say,
                   extra_env: dict[str, str] | None = None) -> Iterator[str]:
    """Start store, Redis (if none answers), gateway, simulator and the workers; yield the
    gateway's URL; stop everything on the way out (also on an error or Ctrl-C)."""
    from interpretrt.launcher.ports import free_ports
    from interpretrt.launcher.settings import LauncherSettings
    from interpretrt.launcher.stack import start_stack

    # The children inherit this process's environment: that is how the key prefix and any
    # job settings reach them. Restored afterwards so a caller's environment is left as it was.
    env = {"INTERPRET_JOBS_KEY_PREFIX": f"interpret-study-{uuid.uuid4().hex[:8]}:",
           **(extra_env or {})}
    saved = {name: os.environ.get(name) for name in env}
    os.environ.update(env)
    try:
        with tempfile.TemporaryDirectory(prefix="interpret-study-") as data:
            gateway, store, simulator = free_ports(3)
            settings = LauncherSettings(data_dir=Path(data), gateway_port=gateway,
                                        store_port=store, simulator_port=simulator,
                                        workers_per_queue=workers_per_queue)
            say(f"starting a local system in {data} ({workers_per_queue} worker(s) per queue)")
            stack = start_stack(settings, say=say)
            try:
                yield stack.urls["gateway"]
            finally:
                stack.stop(say=say)
    finally:
        for name, value in saved.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
