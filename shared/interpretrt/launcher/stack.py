"""The local system: which processes `interpret up` starts, with which environment, in order.

Order: Redis (only when none answers at the configured URL), the store (SQLite in the data dir),
the simulator, the gateway (when installed), one Celery worker per queue, the reconciler loop.
Each waits for the previous to be healthy. One environment serves every child, since each part
reads only its own `INTERPRET_<PART>_*` variables. Stopping goes in reverse order.

A watchdog process starts before any child and stops them all if the launcher dies; once
everything is up, `supervision` restarts a child that exits, alone, with backoff.
"""

from __future__ import annotations

import importlib.util
import signal
import sys
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from interpretrt.jobs import queues
from interpretrt.launcher import health, redis_server
from interpretrt.launcher.children import Child, ChildSpec
from interpretrt.launcher.ports import free_port
from interpretrt.launcher.settings import LauncherSettings
from interpretrt.launcher.supervision import RestartPolicy, Supervisor
from interpretrt.launcher.watchdog import Watchdog
from interpretrt.settings_check import warn_unknown_variables

Say = Callable[[str], None]


@dataclass
class Stack:
    """The running children, in start order, and the URLs people use."""

    settings: LauncherSettings
    log_dir: Path
    children: list[Child] = field(default_factory=list)
    urls: dict[str, str] = field(default_factory=dict)
    watchdog: Watchdog | None = None

    def start(self, spec: ChildSpec) -> Child:
        """Start a child and tell the watchdog about it (call from a long-lived thread)."""
        child = Child(spec, self.log_dir)
        if self.watchdog is not None:
            self.watchdog.add(child.pid)
        return child

    def release(self, child: Child) -> int | None:
        """Stop a child (and what is left of its group), and tell the watchdog it is gone."""
        code = child.stop(self.settings.stop_timeout_s)
        if self.watchdog is not None:
            self.watchdog.remove(child.pid)
        return code

    def restart(self, index: int) -> Child:
        """Start the child at `index` again, in its place in the start order."""
        self.release(self.children[index])
        child = self.children[index] = self.start(self.children[index].spec)
        return child

    def stop(self, say: Say) -> None:
        for child in reversed(self.children):
            running = child.running()
            code = self.release(child)
            say(f"stopped {child.spec.name} (exit {code})" if running else
                f"{child.spec.name} was not running")
        self.children.clear()
        if self.watchdog is not None:
            self.watchdog.close()
            self.watchdog = None


def _environment(settings: LauncherSettings, redis_url: str, data: Path) -> dict[str, str]:
    host = settings.host
    token = settings.store_token.get_secret_value()
    store_url = f"http://{host}:{settings.store_port}"
    simulator_url = f"http://{host}:{settings.simulator_port}"
    return {
        "INTERPRET_DATABASE_URL": f"sqlite:///{data / 'store.db'}",
        "INTERPRET_STORE_HOST": host,
        "INTERPRET_STORE_PORT": str(settings.store_port),
        "INTERPRET_STORE_TOKEN": token,
        "INTERPRET_STORE_URL": store_url,
        "INTERPRET_SIMULATOR_HOST": host,
        "INTERPRET_SIMULATOR_PORT": str(settings.simulator_port),
        "INTERPRET_SIMULATOR_DEMONSTRATIONS_DIR": str(data / "demonstrations"),
        "INTERPRET_GATEWAY_HOST": host,
        "INTERPRET_GATEWAY_PORT": str(settings.gateway_port),
        "INTERPRET_GATEWAY_SIMULATOR_URL": simulator_url,
        "INTERPRET_GATEWAY_REDIS_URL": redis_url,
        "INTERPRET_JOBS_REDIS_URL": redis_url,
        "PYTHONUNBUFFERED": "1",
    }


def gateway_installed() -> bool:
    """The gateway package exists in this checkout with its entry point."""
    try:
        return importlib.util.find_spec("interpretrt.gateway.__main__") is not None
    except ModuleNotFoundError:
        return False


def service_specs(settings: LauncherSettings, env: dict[str, str]) -> list[ChildSpec]:
    """The HTTP services to start, in order."""
    host, py = settings.host, sys.executable
    specs = [
        ChildSpec("store", [py, "-m", "interpretrt.store"], env,
                  f"http://{host}:{settings.store_port}/health",
                  f"http://{host}:{settings.store_port}"),
        ChildSpec("simulator", [py, "-m", "interpretrt.simulator"], env,
                  f"http://{host}:{settings.simulator_port}/health",
                  f"http://{host}:{settings.simulator_port}"),
    ]
    if settings.gateway and gateway_installed():
        specs.append(ChildSpec("gateway", [py, "-m", "interpretrt.gateway"], env,
                               f"http://{host}:{settings.gateway_port}/health",
                               f"http://{host}:{settings.gateway_port}"))
    return specs


def worker_specs(settings: LauncherSettings, env: dict[str, str]) -> list[ChildSpec]:
    """One Celery worker per queue (or `workers_per_queue` of them): the restructure workers run
    `restructure_concurrency` jobs at once each, the others one at a time."""
    specs = []
    for queue in queues.QUEUES:
        concurrency = settings.restructure_concurrency if queue == queues.RESTRUCTURE else 1
        for number in range(1, settings.workers_per_queue + 1):
            name = f"{queue}{number}"
            specs.append(ChildSpec(f"worker-{name}", worker_argv(queue, name, concurrency), env))
    return specs


def worker_argv(queue: str, node: str, concurrency: int = 1) -> list[str]:
    """The command line of one Celery worker on one queue.

    With `concurrency` 1 the task runs in the worker's own process (the `solo` pool); above 1,
    in that many threads of it (the `threads` pool). Never the prefork pool: the sandbox and the
    restructurer's checks start child processes, which its (daemonic) pool processes may not.
    Threads suit the restructure queue, whose jobs wait on the LLM; CPU-bound queues scale out
    by starting more workers.
    """
    if concurrency < 1:
        raise ValueError(f"a worker's concurrency must be 1 or more, not {concurrency}")
    pool = ["--pool", "solo"] if concurrency == 1 else ["--pool", "threads", "--concurrency",
                                                        str(concurrency)]
    return [sys.executable, "-m", "celery", "-A", "interpretrt.jobs.app:celery_app", "worker",
            "-Q", queue, "-n", f"{node}@%h", *pool, "--loglevel", "INFO", "--without-gossip",
            "--without-mingle"]


def reconciler_spec(env: dict[str, str]) -> ChildSpec:
    return ChildSpec("reconciler", [sys.executable, "-m", "interpretrt.jobs.reconciler"], env)


def _start(stack: Stack, spec: ChildSpec, say: Say, cancel: threading.Event | None) -> Child:
    if cancel is not None and cancel.is_set():
        raise health.StartCancelled(f"stopped before starting {spec.name}")
    child = stack.start(spec)
    stack.children.append(child)
    say(f"started {spec.name} (pid {child.pid}, log {child.log_path})")
    if spec.health_url:
        health.wait_until(health.http_ok(spec.health_url), child,
                          stack.settings.start_timeout_s, f"answering {spec.health_url}", cancel,
                          say)
    return child


def _wait_for_workers(stack: Stack, workers: list[Child], redis_url: str,
                      cancel: threading.Event | None, say: Say,
                      env: Mapping[str, str]) -> None:
    from interpretrt.jobs.app import make_celery
    from interpretrt.jobs.settings import JobsSettings

    # Ping where the workers listen: their key prefix is in their environment, which may not
    # be this process's (`start_stack`'s `extra_env`).
    prefix = env.get("INTERPRET_JOBS_KEY_PREFIX")
    settings = (JobsSettings(redis_url=redis_url) if prefix is None
                else JobsSettings(redis_url=redis_url, key_prefix=prefix))
    app = make_celery(settings)
    expected = {child.spec.name.removeprefix("worker-") for child in workers}
    seen: set[str] = set()

    def all_answer() -> bool:
        replies = app.control.ping(timeout=0.5) or []
        seen.update(name.split("@")[0] for reply in replies for name in reply)
        return expected <= seen

    health.wait_until(all_answer, workers[0], stack.settings.start_timeout_s,
                      f"all workers answering a ping ({sorted(expected - seen)} missing)", cancel,
                      say)


def _redis(stack: Stack, data: Path, say: Say, cancel: threading.Event | None) -> str:
    url = stack.settings.redis_url
    if redis_server.redis_answers(url):
        say(f"using the Redis at {url}")
        return url
    binary = redis_server.find_redis_server()
    # not a port the services started next will bind (free now, taken a moment later)
    taken = (stack.settings.gateway_port, stack.settings.store_port,
             stack.settings.simulator_port)
    port = free_port(stack.settings.host, avoid=taken)
    url = f"redis://{stack.settings.host}:{port}/0"
    (data / "redis").mkdir(parents=True, exist_ok=True)
    argv = redis_server.redis_server_argv(binary, port, data / "redis", stack.settings.host)
    child = _start(stack, ChildSpec("redis", argv), say, cancel)
    health.wait_until(lambda: redis_server.redis_answers(url), child,
                      stack.settings.start_timeout_s, f"answering PING at {url}", cancel, say)
    say(f"no Redis answered at {stack.settings.redis_url}: started {binary} at {url}")
    return url


def start_stack(settings: LauncherSettings, say: Say,
                cancel: threading.Event | None = None,
                extra_env: Mapping[str, str] | None = None) -> Stack:
    """Start everything and wait until it is healthy; stops what started if anything fails.

    Setting `cancel` (a signal handler does) stops the start-up at its next wait. `extra_env`
    adds settings for every child (over the launcher's own) without changing this process's
    environment, so a caller that runs two stacks keeps them apart.
    """
    data = settings.data_dir.resolve()
    log_dir = data / "logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    stack = Stack(settings, log_dir)
    try:
        stack.watchdog = Watchdog(log_dir / "watchdog.log", settings.orphan_grace_s)
        say(f"started watchdog (pid {stack.watchdog.pid}, log {log_dir / 'watchdog.log'})")
        redis_url = _redis(stack, data, say, cancel)
        env = {**_environment(settings, redis_url, data), **(extra_env or {})}
        for spec in service_specs(settings, env):
            _start(stack, spec, say, cancel)
            stack.urls[spec.name] = spec.public_url or ""
        workers = [_start(stack, spec, say, cancel) for spec in worker_specs(settings, env)]
        _wait_for_workers(stack, workers, redis_url, cancel, say, env)
        if settings.reconciler:
            _start(stack, reconciler_spec(env), say, cancel)
        stack.urls["redis"] = redis_url
    except BaseException:
        stack.stop(say)
        raise
    return stack


def run_stack(settings: LauncherSettings | None = None, say: Say = print) -> int:
    """`interpret up`: start, print the URLs, wait for Ctrl-C (or SIGTERM), stop everything."""
    settings = settings or LauncherSettings()
    warn_unknown_variables(say)
    stop = threading.Event()
    received: list[int] = []

    def on_signal(signum: int, _frame: object) -> None:
        received.append(signum)
        stop.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        try:
            stack = start_stack(settings, say, cancel=stop)
        except health.StartFailed as exc:
            say(f"could not start the system: {exc}")
            return 1
        except health.StartCancelled as exc:
            say(f"{exc}; everything that had started is stopped")
            return 0
        say("InterPReT is running:")
        # The gateway is what people open; the rest is for whoever debugs.
        for name, url in sorted(stack.urls.items(), key=lambda item: item[0] != "gateway"):
            say(f"  {name:<10} {url}")
        say("Press Ctrl-C to stop.")
        supervisor = Supervisor(stack, say, RestartPolicy.from_settings(settings))
        try:
            while not stop.wait(0.5):
                supervisor.tick()
        finally:
            say(f"stopping (signal {signal.Signals(received[0]).name})" if received else
                "stopping")
            stack.stop(say)
        return 0
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


