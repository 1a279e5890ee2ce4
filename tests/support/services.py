"""One way for a test to run a real service: a child process, its log, its health, its stop.

`Service` starts a command (usually `python -m interpretrt.<service>`) in a session of its own
with extra environment variables, writes its output to `<tmp>/<name>.log`, waits for its health
route, and stops it by signalling its whole process group (a worker's pool, a sandbox child),
never by name. Because the log lives in `tmp`, the suite's conftest hook appends its last lines
to the report of a test that fails while the service is one of its fixtures. A process with no
health route (a Celery worker, `interpret up`) says it is ready in its log: `wait_log` waits for
that line; `send_signal` and `wait_exit` are for a test of how the process itself stops.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Mapping
from pathlib import Path
from types import TracebackType

import httpx

from interpretrt.launcher.ports import free_port

#: Seconds a service may take to answer its health route. Idle, a store or gateway answers in
#: 2-4 s; on the shared 2-core machine at load 14 one start took over a minute (imports of
#: torch and gymnasium competing with a dozen other processes), and 60 s failed a store start
#: in CI with an empty log. Three minutes is three times the slowest start seen and still well
#: inside pytest's 600 s per-test timeout; a service that dies fails at once, not at the end.
HEALTH_TIMEOUT_S = 180.0
#: Seconds a SIGTERM'd service gets to finish before its group is killed.
STOP_TIMEOUT_S = 10.0
#: Lines of the log a failure message quotes.
LOG_TAIL_LINES = 40


def wait_for(check: Callable[[], bool], timeout_s: float, what: str,
             interval_s: float = 0.1) -> None:
    """Poll `check` until it is true; fail with `what` after `timeout_s`."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if check():
            return
        time.sleep(interval_s)
    raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")


class ServiceError(RuntimeError):
    """A service that exited or never became healthy; the message quotes its log."""


class Service:
    """One real process: `with Service("store", ["-m", "interpretrt.store"], env, tmp) as s:`.

    `argv` is run with this Python when it starts with "-m", as given otherwise. `port` is where
    it listens (a free one when None); `health_path` "" means no health route (a Celery worker):
    `start` then returns once the process runs. `clean_env` starts from this process's
    environment without its `INTERPRET_*` variables, so a developer's settings never leak in;
    `cwd` is the folder it runs in (a `.env` file there is read by its settings); `unset` names
    variables of this process's environment the child must not inherit.
    """

    def __init__(self, name: str, argv: list[str], env: Mapping[str, str], tmp: Path, *,
                 port: int | None = None, health_path: str = "/health",
                 timeout_s: float = HEALTH_TIMEOUT_S, clean_env: bool = False,
                 cwd: Path | None = None, unset: tuple[str, ...] = ()) -> None:
        self.name = name
        self.argv = [sys.executable, *argv] if argv[:1] == ["-m"] else list(argv)
        base = {key: value for key, value in os.environ.items()
                if not (clean_env and key.startswith("INTERPRET_")) and key not in unset}
        self.env = {**base, "PYTHONUNBUFFERED": "1", **env}
        self.tmp = tmp
        self.port = free_port() if port is None else port
        self.url = f"http://127.0.0.1:{self.port}"
        self.log_path = tmp / f"{name}.log"
        self.health_path = health_path
        self.timeout_s = timeout_s
        self.cwd = cwd
        self.process: subprocess.Popen[bytes] | None = None

    def __enter__(self) -> Service:
        self.start()
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.stop()

    def start(self) -> Service:
        self.tmp.mkdir(parents=True, exist_ok=True)
        with self.log_path.open("ab") as log:
            self.process = subprocess.Popen(self.argv, env=self.env, cwd=self.cwd, stdout=log,
                                            stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                            start_new_session=True)
        if self.health_path:
            try:
                self.wait_healthy()
            except BaseException:
                self.stop()
                raise
        return self

    def alive(self) -> bool:
        return self.process is not None and self.process.poll() is None

    def healthy(self) -> bool:
        """Whether the health route answers 200 now; raises if the process has exited."""
        if not self.alive():
            code = None if self.process is None else self.process.returncode
            raise ServiceError(f"{self.name} exited with {code} before {self.url}"
                               f"{self.health_path} answered; its log ends:\n{self.log_tail()}")
        try:
            return httpx.get(self.url + self.health_path, timeout=2.0).status_code == 200
        except httpx.HTTPError:
            return False

    def wait_healthy(self) -> None:
        deadline = time.monotonic() + self.timeout_s
        while time.monotonic() < deadline:
            if self.healthy():
                return
            time.sleep(0.2)
        raise ServiceError(f"{self.name} did not answer {self.url}{self.health_path} within "
                           f"{self.timeout_s:.0f} s; its log ends:\n{self.log_tail()}")

    def log(self) -> str:
        try:
            return self.log_path.read_text(errors="replace")
        except FileNotFoundError:
            return ""

    def log_tail(self, lines: int = LOG_TAIL_LINES) -> str:
        return "\n".join(self.log().splitlines()[-lines:]) or "(the log is empty)"

    def wait_log(self, pattern: str, timeout_s: float, interval_s: float = 0.2) -> re.Match[str]:
        """The first match of `pattern` in the log, once it appears; fails quoting the log when
        the process exits first or `timeout_s` passes."""
        found: list[re.Match[str]] = []

        def seen() -> bool:
            match = re.search(pattern, self.log(), re.MULTILINE)
            if match:
                found.append(match)
            return bool(match) or not self.alive()

        try:
            wait_for(seen, timeout_s, f"{pattern!r} in the log of {self.name}", interval_s)
        except AssertionError as error:
            raise ServiceError(f"{error}; its log ends:\n{self.log_tail()}") from None
        if not found:
            raise ServiceError(f"{self.name} exited with {self.returncode()} before its log "
                               f"showed {pattern!r}; its log ends:\n{self.log_tail()}")
        return found[0]

    def returncode(self) -> int | None:
        return None if self.process is None else self.process.poll()

    def send_signal(self, signum: int) -> None:
        """Signal the process alone (not its group): for a process that stops its own children."""
        if self.process is not None:
            self.process.send_signal(signum)

    def wait_exit(self, timeout_s: float) -> int:
        """Its exit code once it exits; fails quoting the log if it is still running after
        `timeout_s`."""
        if self.process is None:
            raise ServiceError(f"{self.name} was never started")
        try:
            return self.process.wait(timeout_s)
        except subprocess.TimeoutExpired:
            raise ServiceError(f"{self.name} still ran {timeout_s:.0f} s after it was told to "
                               f"stop; its log ends:\n{self.log_tail()}") from None

    def kill_group(self, signum: int = signal.SIGKILL) -> None:
        """Signal the process and everything it started (its own session)."""
        if self.process is not None:
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.killpg(self.process.pid, signum)

    def stop(self, timeout_s: float = STOP_TIMEOUT_S) -> None:
        """SIGTERM the group, wait, then SIGKILL what is left of it."""
        if self.process is None:
            return
        if self.alive():
            self.kill_group(signal.SIGTERM)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.process.wait(timeout_s)
        self.kill_group(signal.SIGKILL)
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.process.wait(5)
