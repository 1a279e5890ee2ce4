"""Real processes for the job-system tests: a private redis-server, the store, Celery workers.

Every process runs in its own session so that a test can SIGKILL one worker with everything it
started (its pool process, a sandbox child), the way a container is killed.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import redis

from interpretrt.jobs.settings import JobsSettings
from interpretrt.launcher import redis_server
from interpretrt.launcher.ports import free_ports
from interpretrt.launcher.stack import worker_argv
from tests.support.factories import synthetic_demonstration
from tests.support.services import Service, wait_for

#: Kept importable from here for the modules that still name it so (tests/deploy).
__all__ = ["FAST_JOBS", "System", "make_system", "synthetic_demonstration"]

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
    # Workers here are started by the dozen and many are killed before their first job: the
    # first job that needs the sandbox starts it instead (tests/jobs/test_warm_up.py).
    "INTERPRET_JOBS_WARM_UP_ON_START": "false",
}


@dataclass
class System:
    """A private Redis, a store, and the workers started so far, for one test module."""

    tmp: Path
    redis_port: int
    store_port: int
    env: dict[str, str]
    #: The store's database; None is a SQLite file in `tmp`.
    database_url: str | None = None
    redis_proc: Service | None = None
    store_proc: Service | None = None
    workers: dict[str, Service] = field(default_factory=dict)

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
        self.redis_proc = Service("redis", argv, {}, self.tmp, port=self.redis_port,
                                  health_path="").start()
        wait_for(lambda: redis_server.redis_answers(self.redis_url), 20, "redis-server")

    def start_store(self) -> None:
        database = self.database_url or f"sqlite:///{self.tmp / 'store.db'}"
        env = {**self.env, "INTERPRET_DATABASE_URL": database,
               "INTERPRET_STORE_PORT": str(self.store_port), "INTERPRET_STORE_HOST": "127.0.0.1",
               "INTERPRET_STORE_LOG_LEVEL": "warning"}
        self.store_proc = Service("store", ["-m", "interpretrt.store"], env, self.tmp,
                                  port=self.store_port).start()

    def start_worker(self, queue: str, node: str, *, include: tuple[str, ...] = (),
                     env: dict[str, str] | None = None) -> Service:
        """A Celery worker of `queue`; `include` names extra modules it imports (test hooks
        such as `tests.jobs.claim_pause`), `env` extra variables."""
        argv = worker_argv(queue, node) + (["--include", ",".join(include)] if include else [])
        proc = Service(f"worker-{node}", argv, {**self.env, **(env or {})}, self.tmp,
                       health_path="").start()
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
    }
    return System(tmp=tmp, redis_port=redis_port, store_port=store_port, env=env)
