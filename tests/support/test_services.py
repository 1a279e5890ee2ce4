"""`Service` for a process with no health route: it waits for a line of the log, signals the
process alone and reads its exit code, and fails quoting the log when the process does not do
what was waited for."""

from __future__ import annotations

import signal
import sys
from pathlib import Path

import pytest

from tests.support.services import Service, ServiceError

#: Prints a line with an inherited variable, then waits for SIGINT and exits 3.
_WAITER = """
import os, signal, sys, time
signal.signal(signal.SIGINT, lambda *_: sys.exit(3))
print("ready; secret=" + os.environ.get("TEST_SERVICE_SECRET", "unset"), flush=True)
while True:
    time.sleep(0.05)
"""


def test_a_process_is_followed_by_its_log_and_stopped_by_a_signal(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("TEST_SERVICE_SECRET", "inherited")
    with Service("waiter", [sys.executable, "-c", _WAITER], {}, tmp_path, health_path="",
                 unset=("TEST_SERVICE_SECRET",)) as waiter:
        match = waiter.wait_log(r"^ready; secret=(\w+)$", 30)
        assert match.group(1) == "unset"  # `unset` kept the variable from the child
        waiter.send_signal(signal.SIGINT)
        assert waiter.wait_exit(10) == 3
        assert waiter.log_path == tmp_path / "waiter.log"


def test_a_process_that_exits_before_its_line_fails_quoting_its_log(tmp_path: Path) -> None:
    script = "print('starting'); raise SystemExit(7)"
    refused = pytest.raises(ServiceError, match=r"quitter exited with 7 before its log "
                                                r"showed 'ready'(.|\n)*starting")
    with Service("quitter", [sys.executable, "-c", script], {}, tmp_path,
                 health_path="") as quitter, refused:
        quitter.wait_log("ready", 30)


def test_a_process_that_will_not_stop_fails_quoting_its_log(tmp_path: Path) -> None:
    script = "import signal, time; signal.signal(signal.SIGINT, signal.SIG_IGN); " \
             "print('stubborn', flush=True); time.sleep(60)"
    with Service("stubborn", [sys.executable, "-c", script], {}, tmp_path,
                 health_path="") as stubborn:
        stubborn.wait_log("stubborn", 30)
        stubborn.send_signal(signal.SIGINT)
        with pytest.raises(ServiceError, match=r"stubborn still ran 1 s after(.|\n)*stubborn"):
            stubborn.wait_exit(1)
