"""`interpret up` as a subprocess: it starts everything, answers on every health route, and on
SIGINT stops every child it started (no orphans left behind)."""

from __future__ import annotations

import signal
from pathlib import Path

import httpx
import pytest

from interpretrt.launcher.stack import gateway_installed
from tests.jobs.launcher_process import alive, group_members, interpret_up
from tests.support.services import wait_for

pytestmark = pytest.mark.slow


def test_up_starts_everything_and_sigint_stops_every_child(tmp_path: Path) -> None:
    # The launcher is given a Redis URL nobody listens on: it starts a Redis of its own.
    with interpret_up(tmp_path) as up:
        up.wait_running(180)
        text = up.text()
        children = up.started()
        assert {"redis", "store", "simulator", "worker-restructure1", "worker-train1",
                "worker-evaluate1", "reconciler"} <= set(children), text
        assert "no Redis answered" in text
        assert ("gateway" in children) == gateway_installed(), text
        for name in ("store", "simulator") + (("gateway",) if "gateway" in children else ()):
            response = httpx.get(f"http://127.0.0.1:{up.ports[name]}/health", timeout=5)
            assert response.status_code == 200, (name, response.text)
        assert (tmp_path / "data" / "store.db").exists()

        up.service.send_signal(signal.SIGINT)
        assert up.service.wait_exit(60) == 0, up.text()
        for name, pid in children.items():
            wait_for(lambda pid=pid: not alive(pid) and not group_members(pid), 10,
                     f"{name} (pid {pid}) and its process group to be gone")
