"""`interpret bench restructure-load`: N participants press Train at once while the LLM takes
`llm_delay_s` per call; how long each waits for their structure, with one solo worker (the
baseline, one restructure at a time) and then with one threads-pool worker, in the same run.

It starts what it needs on loopback: a private redis-server, the store (SQLite in a temporary
folder), a chat-completions endpoint that answers every call after the delay
(`llm_loopback.SlowChatServer`), and per phase one restructure worker (`worker_argv`, as
`interpret up` and the images start it). Participants are structured-agent participants with an
instruction each (their own prompt: the cache never answers for another); each press is
`dispatch.submit_train_and_test`, what the gateway's train route calls, from a thread per
participant. No train worker runs: the wait measured is from the press (the train-and-test's
creation) to its restructure stage's end (the store's timestamps), the part of a press a
restructure worker governs. Every restructure must succeed once (one attempt, one LLM call).
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from interpretrt.bench.llm_loopback import MODEL, SlowChatServer, valid_reply
from interpretrt.jobs import chain, dispatch, queues
from interpretrt.jobs.app import make_celery
from interpretrt.jobs.context import JobContext
from interpretrt.jobs.settings import JobsSettings
from interpretrt.jobs.store_client import JobStoreClient
from interpretrt.launcher import health, redis_server
from interpretrt.launcher.children import Child, ChildSpec
from interpretrt.launcher.ports import free_port
from interpretrt.launcher.stack import worker_argv
from interpretrt.store_api import schemas as s

Say = Callable[[str], None]
TOKEN = "bench-store-token"
START_TIMEOUT_S = 300.0


@dataclass
class RestructureLoadOptions:
    participants: int = 20
    llm_delay_s: float = 3.0
    concurrency: int = 20


@dataclass
class Phase:
    """One worker's run: each participant's wait (s), and what the LLM saw."""

    name: str
    concurrency: int
    waits_s: list[float] = field(default_factory=list)
    llm_calls: int = 0
    llm_max_in_flight: int = 0
    wall_s: float = 0.0

    @property
    def median_s(self) -> float:
        return statistics.median(self.waits_s)

    @property
    def max_s(self) -> float:
        return max(self.waits_s)


class _System:
    """Redis, the store, and the worker of the current phase, as children of this process."""

    def __init__(self, folder: Path, llm_url: str, say: Say) -> None:
        self.folder, self.say = folder, say
        self.children: list[Child] = []
        host = "127.0.0.1"
        redis_port = free_port(host)
        self.redis_url = f"redis://{host}:{redis_port}/0"
        store_port = free_port(host, avoid=(redis_port,))
        self.store_url = f"http://{host}:{store_port}"
        self.env = {
            "INTERPRET_JOBS_REDIS_URL": self.redis_url, "INTERPRET_JOBS_KEY_PREFIX": "bench:",
            "INTERPRET_STORE_URL": self.store_url, "INTERPRET_STORE_TOKEN": TOKEN,
            "INTERPRET_STORE_HOST": host, "INTERPRET_STORE_PORT": str(store_port),
            "INTERPRET_DATABASE_URL": f"sqlite:///{folder / 'store.db'}",
            "INTERPRET_STORE_LOG_LEVEL": "warning",
            "INTERPRET_LLM_PROVIDER": "openai", "INTERPRET_LLM_BASE_URL": llm_url,
            "INTERPRET_LLM_MODEL": MODEL, "INTERPRET_LLM_API_KEY": "bench-key",
            "INTERPRET_LLM_MAX_RETRIES": "0",
            "PYTHONUNBUFFERED": "1",
        }
        self._redis_port = redis_port

    def start(self) -> None:
        (self.folder / "redis").mkdir()
        argv = redis_server.redis_server_argv(redis_server.find_redis_server(),
                                              self._redis_port, self.folder / "redis")
        redis_child = self._child(ChildSpec("redis", argv, self.env))
        health.wait_until(lambda: redis_server.redis_answers(self.redis_url), redis_child,
                          START_TIMEOUT_S, f"redis answering at {self.redis_url}")
        store = self._child(ChildSpec("store", [sys.executable, "-m", "interpretrt.store"],
                                      self.env))
        health.wait_until(health.http_ok(f"{self.store_url}/health"), store, START_TIMEOUT_S,
                          "the store answering")

    def start_worker(self, node: str, concurrency: int) -> Child:
        # a cache of its own: the baseline's answers must not answer the next phase's calls
        env = {**self.env, "INTERPRET_LLM_CACHE_DIR": str(self.folder / f"cache-{node}")}
        worker = self._child(ChildSpec(f"worker-{node}",
                                       worker_argv(queues.RESTRUCTURE, node, concurrency), env))
        app = make_celery(self.jobs_settings())

        def answers() -> bool:
            replies = app.control.ping(timeout=0.5) or []
            return any(name.startswith(f"{node}@") for reply in replies for name in reply)

        health.wait_until(answers, worker, START_TIMEOUT_S, f"worker {node} answering a ping",
                          say=self.say)
        return worker

    def jobs_settings(self) -> JobsSettings:
        return JobsSettings(redis_url=self.redis_url, key_prefix="bench:")

    def _child(self, spec: ChildSpec) -> Child:
        child = Child(spec, self.folder)
        self.children.append(child)
        return child

    def stop(self) -> None:
        for child in reversed(self.children):
            child.stop(15.0)
        self.children.clear()


def _run_phase(system: _System, context: JobContext, llm: SlowChatServer, name: str,
               concurrency: int, participants: int, say: Say) -> Phase:
    say(f"{name}: starting one restructure worker at concurrency {concurrency}")
    worker = system.start_worker(name, concurrency)
    study = context.store.create_study(f"restructure-load {name}").id
    people = []
    for n in range(participants):
        person = context.store.create_participant(study, condition="interpret")
        context.store.add_instruction(person.id, f"never go faster than {30 + n}")
        people.append(person.id)
    calls_before, llm.max_in_flight = llm.requests, 0
    press = threading.Barrier(participants)

    def press_train(participant_id: int) -> str:
        press.wait()
        return dispatch.submit_train_and_test(context, participant_id).id

    started = time.monotonic()
    with ThreadPoolExecutor(participants) as pool:
        parents = list(pool.map(press_train, people))
    say(f"{name}: {participants} participants pressed Train; waiting for their structures")
    phase = Phase(name, concurrency)
    restructures: list[s.Job] = []
    for parent_id in parents:
        parent = context.store.get_job(parent_id)
        child = _wait_done(context, chain.child_id(parent_id, "restructure"), worker)
        if child.state != "succeeded" or child.attempts != 1:
            raise RuntimeError(f"restructure {child.id} ended {child.state} after "
                               f"{child.attempts} attempt(s): {child.error}")
        assert child.finished_at is not None
        restructures.append(child)
        phase.waits_s.append((child.finished_at - parent.created_at).total_seconds())
    phase.wall_s = time.monotonic() - started
    phase.llm_calls = llm.requests - calls_before
    phase.llm_max_in_flight = llm.max_in_flight
    if phase.llm_calls != participants:
        repaired = sum(1 for job in restructures if (job.result or {}).get(
            "restructure_attempts", 1) > 1)
        raise RuntimeError(f"{name}: the LLM got {phase.llm_calls} calls for {participants} "
                           f"restructures (each should ask once; {repaired} needed a repair)")
    worker.stop(15.0)
    return phase


def _wait_done(context: JobContext, job_id: str, worker: Child) -> s.Job:
    while True:
        job = context.store.get_job(job_id)
        if job.state in ("succeeded", "failed"):
            return job
        if not worker.running():
            raise RuntimeError(f"the worker exited while job {job_id} was {job.state}:\n"
                               f"{worker.log_tail()}")
        time.sleep(0.2)


def run_restructure_load(options: RestructureLoadOptions, say: Say = print) -> list[Phase]:
    """Both phases, solo first; raises `RuntimeError` if a restructure did not end once."""
    with tempfile.TemporaryDirectory(prefix="interpret-restructure-load-") as tmp, \
            SlowChatServer(options.llm_delay_s, valid_reply()) as llm:
        system = _System(Path(tmp), llm.base_url, say)
        try:
            system.start()
            context = JobContext.create(system.jobs_settings(),
                                        store=JobStoreClient(system.store_url, TOKEN))
            try:
                return [_run_phase(system, context, llm, name, concurrency,
                                   options.participants, say)
                        for name, concurrency in (("solo", 1),
                                                  ("threads", options.concurrency))]
            finally:
                context.close()
        finally:
            system.stop()


def report(phases: list[Phase], options: RestructureLoadOptions) -> list[str]:
    """The table and the ratios, as lines."""
    lines = [f"{options.participants} participants press Train at once; the LLM answers each "
             f"call after {options.llm_delay_s:g} s",
             f"{'worker':<26}{'median wait':>13}{'max wait':>11}{'LLM calls at once':>19}"
             f"{'wall':>9}"]
    for phase in phases:
        label = f"{phase.name} (concurrency {phase.concurrency})"
        lines.append(f"{label:<26}{phase.median_s:>12.1f}s{phase.max_s:>10.1f}s"
                     f"{phase.llm_max_in_flight:>19d}{phase.wall_s:>8.1f}s")
    solo, threads = phases
    lines.append(f"solo / threads: median wait x{solo.median_s / threads.median_s:.1f}, "
                 f"max wait x{solo.max_s / threads.max_s:.1f}")
    return lines
