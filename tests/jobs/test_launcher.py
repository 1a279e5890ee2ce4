"""`interpret up` as a subprocess: it starts everything, answers on every health route, and on
SIGINT stops every child it started (no orphans left behind)."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import httpx
import pytest

from interpretrt.launcher.ports import free_ports
from interpretrt.launcher.stack import gateway_installed
from tests.support.services import wait_for

pytestmark = pytest.mark.slow


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return True


def _group_members(pgid: int) -> list[int]:
    members = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid:  # field 5 of stat: process group id
            members.append(int(entry.name))
    return members


def test_up_starts_everything_and_sigint_stops_every_child(tmp_path: Path) -> None:
    *chosen, dead_redis_port = free_ports(4)
    ports = dict(zip(("gateway", "store", "simulator"), chosen, strict=True))
    dead_redis = f"redis://127.0.0.1:{dead_redis_port}/0"  # nobody listens: the launcher starts one
    env = {**os.environ, "INTERPRET_LAUNCHER_REDIS_URL": dead_redis,
           "INTERPRET_LAUNCHER_GATEWAY_PORT": str(ports["gateway"]),
           "INTERPRET_LAUNCHER_STORE_PORT": str(ports["store"]),
           "INTERPRET_LAUNCHER_SIMULATOR_PORT": str(ports["simulator"]),
           "INTERPRET_LAUNCHER_START_TIMEOUT_S": "120"}
    env.pop("REDIS_URL", None)
    out = tmp_path / "up.log"
    with open(out, "wb") as log:
        launcher = subprocess.Popen(
            [sys.executable, "-c", "from interpretrt.cli.main import main; main()", "up",
             "--data-dir", str(tmp_path / "data")],
            env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        wait_for(lambda: "Press Ctrl-C" in out.read_text() or launcher.poll() is not None,
                 180, "interpret up to report it is running", interval_s=0.5)
        text = out.read_text()
        assert launcher.poll() is None, text
        children = {name: int(pid) for name, pid in
                    re.findall(r"started (\S+) \(pid (\d+)", text)}
        assert {"redis", "store", "simulator", "worker-restructure1", "worker-train1",
                "worker-evaluate1", "reconciler"} <= set(children), text
        assert "no Redis answered" in text
        assert ("gateway" in children) == gateway_installed(), text
        for name in ("store", "simulator") + (("gateway",) if "gateway" in children else ()):
            response = httpx.get(f"http://127.0.0.1:{ports[name]}/health", timeout=5)
            assert response.status_code == 200, (name, response.text)
        assert (tmp_path / "data" / "store.db").exists()

        launcher.send_signal(signal.SIGINT)
        assert launcher.wait(60) == 0, out.read_text()
        for name, pid in children.items():
            wait_for(lambda pid=pid: not _alive(pid) and not _group_members(pid), 10,
                     f"{name} (pid {pid}) and its process group to be gone")
    finally:
        if launcher.poll() is None:
            os.killpg(launcher.pid, signal.SIGKILL)
            launcher.wait(10)
