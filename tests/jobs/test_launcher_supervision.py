"""`interpret up` keeps running when a child dies, and takes every child with it when it dies.

Real processes throughout: the launcher as a subprocess with its own redis-server, children
killed with SIGKILL the way the kernel's OOM killer or a stray `kill -9` would.
"""

from __future__ import annotations

import os
import re
import signal
import socket
from pathlib import Path

import httpx
import pytest
import redis
from kombu.exceptions import OperationalError

from interpretrt.jobs.app import make_celery
from interpretrt.jobs.settings import JobsSettings
from tests.jobs.launcher_process import MARKER, alive, group_members, interpret_up, marked
from tests.support.services import wait_for

pytestmark = pytest.mark.slow

#: Quick backoff so that a test sees restarts, and the "failing" verdict, within seconds.
QUICK_RESTARTS = {"INTERPRET_LAUNCHER_RESTART_INITIAL_S": "0.5",
                  "INTERPRET_LAUNCHER_RESTART_MAX_S": "2",
                  "INTERPRET_LAUNCHER_FAILING_CRASHES": "3",
                  "INTERPRET_LAUNCHER_FAILING_WINDOW_S": "60",
                  "INTERPRET_LAUNCHER_ORPHAN_GRACE_S": "3"}
#: The launcher's own processes (watchdog included) must be gone within this after its death.
GONE_WITHIN_S = 15


def _health(port: int) -> int:
    return httpx.get(f"http://127.0.0.1:{port}/health", timeout=5).status_code


def _worker_answers(redis_url: str, node: str) -> bool:
    app = make_celery(JobsSettings(redis_url=redis_url))
    try:
        replies = app.control.ping(destination=[f"{node}@{socket.gethostname()}"], timeout=1.0)
    except (redis.RedisError, OperationalError, OSError):
        return False  # Redis itself is being restarted
    finally:
        app.close()
    return bool(replies)


def _assert_all_gone(pids: dict[str, int], marker: str) -> None:
    def gone() -> bool:
        return not marked(marker) and not any(
            alive(pid) or group_members(pid) for pid in pids.values())

    wait_for(gone, GONE_WITHIN_S, f"every process of the launcher to be gone "
             f"(left: {marked(marker)}; printed: {pids})", interval_s=0.25)


def test_a_killed_worker_and_store_come_back_alone(tmp_path: Path) -> None:
    with interpret_up(tmp_path, QUICK_RESTARTS) as up:
        up.wait_running()
        before = up.started()
        redis_url = re.search(r"^\s+redis\s+(\S+)", up.text(), re.MULTILINE)
        assert redis_url, up.text()
        # children get the launcher's environment: PYTHONPATH (this checkout) and the marker
        environ = Path(f"/proc/{before['worker-train1']}/environ").read_bytes().split(b"\0")
        assert f"{MARKER}={up.marker}".encode() in environ
        assert [v for v in environ if v.startswith(b"PYTHONPATH=")] == (
            [f"PYTHONPATH={os.environ['PYTHONPATH']}".encode()]
            if "PYTHONPATH" in os.environ else [])

        os.kill(before["worker-train1"], signal.SIGKILL)
        line = up.wait_output(r"worker-train1 \(pid \d+\) exited with [^\n]*\n", 20).group(0)
        assert f"(pid {before['worker-train1']}) exited with signal SIGKILL" in line, line
        assert "restarting it in 0.5 s" in line, line
        up.wait_output(r"restarted worker-train1 \(pid \d+", 20)
        after = up.started()
        assert after["worker-train1"] != before["worker-train1"]
        assert alive(after["worker-train1"])
        wait_for(lambda: _worker_answers(redis_url.group(1), "train1"), 90,
                 "the restarted train worker to answer a ping", interval_s=1)
        # the rest kept running, untouched
        for name in ("redis", "store", "simulator", "gateway", "worker-restructure1",
                     "worker-evaluate1", "reconciler"):
            if name in before:
                assert after[name] == before[name] and alive(before[name]), (name, up.text())
        for name in ("store", "simulator", "gateway"):
            if name in before:
                assert _health(up.ports[name]) == 200, name

        # the private Redis comes back on its port, and the workers find it again
        os.kill(before["redis"], signal.SIGKILL)
        up.wait_output(r"restarted redis \(pid \d+", 20)
        wait_for(lambda: _worker_answers(redis_url.group(1), "restructure1"), 90,
                 "a worker to answer a ping through the restarted Redis", interval_s=1)

        # an HTTP service comes back on its port; the gateway keeps its pid
        os.kill(before["store"], signal.SIGKILL)
        up.wait_output(r"store answers \S+ again", 90)
        assert up.started()["store"] != before["store"]
        assert _health(up.ports["store"]) == 200
        if "gateway" in before:
            assert up.started()["gateway"] == before["gateway"] and alive(before["gateway"])
            assert _health(up.ports["gateway"]) == 200

        # a child that keeps crashing is reported as failing, and still restarted
        for _ in range(3):
            pid = up.started()["reconciler"]
            os.kill(pid, signal.SIGKILL)
            wait_for(lambda pid=pid: up.started()["reconciler"] != pid, 20,
                     "the reconciler to be restarted")
        assert "reconciler is FAILING: 3 crashes within 60 s" in up.text(), up.text()
        assert alive(up.started()["reconciler"])

        # Ctrl-C still stops everything, in reverse start order
        final = up.started()
        up.process.send_signal(signal.SIGINT)
        assert up.process.wait(60) == 0, up.text()
        stopped = re.findall(r"^stopped (\S+) \(exit", up.text(), re.MULTILINE)
        started_order = [name for name in dict.fromkeys(
            re.findall(r"^started (\S+) \(pid", up.text(), re.MULTILINE)) if name != "watchdog"]
        assert stopped == list(reversed(started_order)), up.text()
        _assert_all_gone(final, up.marker)


def test_a_launcher_killed_after_start_up_takes_every_child_with_it(tmp_path: Path) -> None:
    with interpret_up(tmp_path, QUICK_RESTARTS) as up:
        up.wait_running()
        children = up.started()
        assert {"watchdog", "redis", "store", "simulator", "worker-train1",
                "reconciler"} <= set(children)
        assert len(marked(up.marker)) >= len(children)
        os.kill(up.process.pid, signal.SIGKILL)
        up.process.wait(10)
        _assert_all_gone(children, up.marker)


@pytest.mark.parametrize("moment", ["started store", "started worker-restructure1"])
def test_a_launcher_killed_while_starting_takes_every_child_with_it(tmp_path: Path,
                                                                     moment: str) -> None:
    with interpret_up(tmp_path, QUICK_RESTARTS) as up:
        up.wait_output(re.escape(moment), 120, interval_s=0.05)
        os.kill(up.process.pid, signal.SIGKILL)
        up.process.wait(10)
        assert "Press Ctrl-C" not in up.text()  # it really was still starting
        _assert_all_gone(up.started(), up.marker)


def test_sigterm_while_starting_stops_everything_at_once(tmp_path: Path) -> None:
    with interpret_up(tmp_path, QUICK_RESTARTS) as up:
        up.wait_output(r"started store", 120, interval_s=0.05)
        up.process.send_signal(signal.SIGTERM)
        assert up.process.wait(30) == 0, up.text()
        assert "Press Ctrl-C" not in up.text()
        assert "everything that had started is stopped" in up.text(), up.text()
        _assert_all_gone(up.started(), up.marker)
