"""Real processes for the job-system tests: a private redis-server, the store, Celery workers.

Every process runs in its own session so that a test can SIGKILL one worker with everything it
started (its pool process, a sandbox child), the way a container is killed.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import numpy as np
import redis

from interpretrt.carracing.start import NOMINAL_START
from interpretrt.demonstration import Demonstration
from interpretrt.jobs.settings import JobsSettings
from interpretrt.launcher import redis_server
from interpretrt.launcher.ports import free_ports
from interpretrt.launcher.stack import worker_argv

#: Settings that make the plumbing quick: tiny training, short test drives, fast recovery.
FAST_JOBS = {
    "INTERPRET_JOBS_LEASE_S": "4",
    # a beat a second, lost after four missed: the same tolerance as the 4 s lease
    "INTERPRET_JOBS_HEARTBEAT_INTERVAL_S": "1",
    "INTERPRET_JOBS_HEARTBEAT_MISSES": "4",
    "INTERPRET_JOBS_VISIBILITY_TIMEOUT_S": "300",
    "INTERPRET_JOBS_QUEUED_GRACE_S": "2",
    "INTERPRET_JOBS_RECONCILE_INTERVAL_S": "1",
    "INTERPRET_JOBS_TRAIN_BATCHES": "20",
    "INTERPRET_JOBS_ROLLOUT_MAX_STEPS": "40",
}


def wait_for(check: Callable[[], bool], timeout_s: float, what: str,
             interval_s: float = 0.1) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if check():
            return
        time.sleep(interval_s)
    raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")


@dataclass
class Proc:
    """A started process with its log file."""

    name: str
    process: subprocess.Popen[bytes]
    log_path: Path

    def alive(self) -> bool:
        return self.process.poll() is None

    def kill_group(self, signum: int = signal.SIGKILL) -> None:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(self.process.pid, signum)

    def stop(self, timeout_s: float = 10.0) -> None:
        if self.alive():
            self.kill_group(signal.SIGTERM)
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.process.wait(timeout_s)
        self.kill_group(signal.SIGKILL)
        self.process.wait(5)

    def log(self) -> str:
        return self.log_path.read_text(errors="replace")


def start_process(name: str, argv: list[str], env: dict[str, str], log_dir: Path) -> Proc:
    log_path = log_dir / f"{name}.log"
    with open(log_path, "ab") as log:
        process = subprocess.Popen(argv, env={**os.environ, **env}, stdout=log,
                                   stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                   start_new_session=True)
    return Proc(name, process, log_path)


@dataclass
class System:
    """A private Redis, a store, and the workers started so far, for one test module."""

    tmp: Path
    redis_port: int
    store_port: int
    env: dict[str, str]
    #: The store's database; None is a SQLite file in `tmp`.
    database_url: str | None = None
    redis_proc: Proc | None = None
    store_proc: Proc | None = None
    workers: dict[str, Proc] = field(default_factory=dict)

    @property
    def redis_url(self) -> str:
        return f"redis://127.0.0.1:{self.redis_port}/0"

    @property
    def store_url(self) -> str:
        return f"http://127.0.0.1:{self.store_port}"

    def jobs_settings(self) -> JobsSettings:
        return JobsSettings(**{key.removeprefix("INTERPRET_JOBS_").lower(): value
                               for key, value in self.env.items()
                               if key.startswith("INTERPRET_JOBS_")})

    def redis(self) -> redis.Redis:
        return redis.Redis.from_url(self.redis_url)

    def start_redis(self) -> None:
        binary = redis_server.find_redis_server()
        data = self.tmp / "redis"
        data.mkdir(exist_ok=True)
        argv = redis_server.redis_server_argv(binary, self.redis_port, data)
        self.redis_proc = start_process("redis", argv, {}, self.tmp)
        wait_for(lambda: redis_server.redis_answers(self.redis_url), 20, "redis-server")

    def start_store(self) -> None:
        database = self.database_url or f"sqlite:///{self.tmp / 'store.db'}"
        env = {**self.env, "INTERPRET_DATABASE_URL": database,
               "INTERPRET_STORE_PORT": str(self.store_port), "INTERPRET_STORE_HOST": "127.0.0.1",
               "INTERPRET_STORE_LOG_LEVEL": "warning"}
        self.store_proc = start_process("store", [sys.executable, "-m", "interpretrt.store"], env,
                                        self.tmp)

        def healthy() -> bool:
            assert self.store_proc is not None and self.store_proc.alive(), self.store_proc.log()
            try:
                return httpx.get(f"{self.store_url}/health", timeout=1).is_success
            except httpx.HTTPError:
                return False

        wait_for(healthy, 60, "the store's /health")

    def start_worker(self, queue: str, node: str, *, include: tuple[str, ...] = (),
                     env: dict[str, str] | None = None) -> Proc:
        """A Celery worker of `queue`; `include` names extra modules it imports (test hooks
        such as `tests.jobs.claim_pause`), `env` extra variables."""
        argv = worker_argv(queue, node) + (["--include", ",".join(include)] if include else [])
        proc = start_process(f"worker-{node}", argv, {**self.env, **(env or {})}, self.tmp)
        self.workers[node] = proc
        return proc

    def wait_workers_ready(self, nodes: list[str], timeout_s: float = 240) -> None:
        # Each worker imports torch and gymnasium: six of them starting at once on a shared,
        # loaded 2-core machine (load 14) took over 60 s; a live log keeps a slow start from
        # being mistaken for a hang (a dead worker fails at once through `alive()`).
        def ready() -> bool:
            for node in nodes:
                proc = self.workers[node]
                assert proc.alive(), proc.log()[-3000:]
                if " ready." not in proc.log():
                    return False
            return True

        wait_for(ready, timeout_s, f"workers {nodes} ready", interval_s=0.3)

    def stop(self) -> None:
        for proc in self.workers.values():
            proc.stop()
        for proc in (self.store_proc, self.redis_proc):
            if proc is not None:
                proc.stop()


def make_system(tmp: Path) -> System:
    redis_port, store_port = free_ports(2)
    env = {
        **FAST_JOBS,
        "INTERPRET_JOBS_REDIS_URL": f"redis://127.0.0.1:{redis_port}/0",
        "INTERPRET_JOBS_KEY_PREFIX": f"t{os.getpid()}:",
        "INTERPRET_STORE_URL": f"http://127.0.0.1:{store_port}",
        "INTERPRET_STORE_TOKEN": "dev-store-token",
        "INTERPRET_SANDBOX_WALL_SECONDS": "120",
        "PYTHONUNBUFFERED": "1",
    }
    return System(tmp=tmp, redis_port=redis_port, store_port=store_port, env=env)


def synthetic_demonstration(seed: int, steps: int = 120) -> Demonstration:
    """A valid demonstration with random states and a steering rule (plumbing tests only)."""
    rng = np.random.default_rng(seed)
    tiles = rng.uniform(-0.5, 0.5, size=(steps, 8, 7)).astype(np.float32)
    indicators = rng.uniform(0.0, 0.6, size=(steps, 7)).astype(np.float32)
    steer = np.clip(-2.0 * tiles[:, 0, 0], -1, 1)
    actions = np.stack([steer, np.full(steps, 0.5), np.zeros(steps)], axis=1).astype(np.float32)
    return Demonstration(track_seed=1234, start=NOMINAL_START, tiles=tiles,
                         indicators=indicators, actions=actions, source="synthetic:plumbing")
