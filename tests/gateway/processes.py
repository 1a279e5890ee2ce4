"""Starting the real services of a test as child processes, and stopping exactly those.

`ServiceProcess` runs `python -m <module>` with extra environment variables, waits for its health
route, and on exit terminates that one process (by its pid, never by name). Its output goes to a
log file whose tail is shown when the service fails to come up.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path
from types import TracebackType

import httpx


class ServiceProcess:
    """One service process: `with ServiceProcess(...) as service: service.url ...`."""

    def __init__(self, name: str, args: list[str], env: dict[str, str], port: int,
                 log_dir: Path, health_path: str = "/health", timeout_s: float = 60.0) -> None:
        self.name = name
        self.args = args
        self.env = {**os.environ, **env}
        self.port = port
        self.url = f"http://127.0.0.1:{port}"
        self.log_path = log_dir / f"{name}.log"
        self.health_path = health_path
        self.timeout_s = timeout_s
        self.process: subprocess.Popen[bytes] | None = None

    def __enter__(self) -> ServiceProcess:
        self.start()
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.stop()

    def start(self) -> None:
        log = self.log_path.open("wb")
        self.process = subprocess.Popen([sys.executable, *self.args], env=self.env,
                                        stdout=log, stderr=subprocess.STDOUT)
        log.close()
        if self.health_path:
            self._wait_healthy()

    def _wait_healthy(self) -> None:
        assert self.process is not None
        deadline = time.monotonic() + self.timeout_s
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"{self.name} exited with {self.process.returncode}:\n"
                                   f"{self.log_tail()}")
            try:
                if httpx.get(self.url + self.health_path, timeout=1.0).status_code == 200:
                    return
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        self.stop()
        raise RuntimeError(f"{self.name} did not become healthy in {self.timeout_s}s:\n"
                           f"{self.log_tail()}")

    def log_tail(self, lines: int = 40) -> str:
        try:
            return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-lines:])
        except FileNotFoundError:
            return "(no log)"

    def stop(self) -> None:
        if self.process is None or self.process.poll() is not None:
            return
        self.process.terminate()
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait(timeout=10)
