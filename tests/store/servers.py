"""A real store process for the tests: `python -m interpretrt.store` on a free port."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import httpx

from interpretrt.launcher.ports import free_port


class StoreServer:
    """Starts the store (migrations, then uvicorn) and stops it; `url` is where it listens."""

    def __init__(self, database_url: str, token: str, log_path: Path,
                 extra_env: dict[str, str] | None = None) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        self.log_path = log_path
        env = {key: value for key, value in os.environ.items()
               if not key.startswith("INTERPRET_") and key != "DATABASE_URL"}
        env.update(INTERPRET_DATABASE_URL=database_url, INTERPRET_STORE_TOKEN=token,
                   INTERPRET_STORE_PORT=str(self.port), INTERPRET_STORE_LOG_LEVEL="warning")
        env.update(extra_env or {})
        self._log = log_path.open("wb")
        self.process = subprocess.Popen([sys.executable, "-m", "interpretrt.store"], env=env,
                                        stdout=self._log, stderr=subprocess.STDOUT)
        self._wait_healthy()

    def _wait_healthy(self, timeout_s: float = 60.0) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"the store exited with {self.process.returncode}:\n"
                                   f"{self.log_path.read_text()}")
            try:
                if httpx.get(f"{self.url}/health", timeout=1.0).status_code == 200:
                    return
            except httpx.TransportError:
                pass
            time.sleep(0.1)
        self.stop()
        raise RuntimeError(f"the store did not become healthy:\n{self.log_path.read_text()}")

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._log.close()
