"""The real system for the browser tests, started the way `interpret up` starts it.

The launcher (`interpretrt.launcher.stack.start_stack`) starts the store, the simulator, one
Celery worker per queue and the reconciler on free ports with a SQLite store in a temporary
folder, and the gateway, which serves the pages. Jobs use the machine's Redis under a key prefix
of their own, and train with a small budget so a test stays short.
"""

from __future__ import annotations

import uuid
from dataclasses import dataclass
from pathlib import Path

from interpretrt.launcher import stack as launcher
from interpretrt.launcher.ports import free_ports
from interpretrt.launcher.settings import LauncherSettings

EXPERIMENTER_KEY = "web-test-experimenter-key-0123"
#: A small training budget and a short test drive: the pages are under test, not the learning.
FAST_JOBS = {
    "INTERPRET_JOBS_TRAIN_BATCHES": "30",
    "INTERPRET_JOBS_ROLLOUT_MAX_STEPS": "250",
    "INTERPRET_SIMULATOR_EVALUATION_PROCESSES": "1",
}


@dataclass
class WebSystem:
    stack: launcher.Stack
    url: str
    log_dir: Path

    def stop(self) -> None:
        self.stack.stop(lambda _line: None)


def start_system(data_dir: Path) -> WebSystem:
    extra = {**FAST_JOBS, "INTERPRET_JOBS_KEY_PREFIX": f"web-{uuid.uuid4().hex[:8]}:",
             "INTERPRET_GATEWAY_EXPERIMENTER_KEY": EXPERIMENTER_KEY,
             "INTERPRET_GATEWAY_LOG_LEVEL": "warning"}
    # Given to the launcher's children only: this process's environment stays as it was, so
    # the tests that run after (in any order) never inherit this stack's key or prefix.
    gateway, store, simulator = free_ports(3)
    settings = LauncherSettings(data_dir=data_dir, gateway_port=gateway, store_port=store,
                                simulator_port=simulator, start_timeout_s=180)
    stack = launcher.start_stack(settings, lambda _line: None, extra_env=extra)
    return WebSystem(stack, f"http://127.0.0.1:{settings.gateway_port}", data_dir / "logs")
