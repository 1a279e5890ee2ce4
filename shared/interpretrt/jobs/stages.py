"""The frame every task runs its stage in: claim, run with heartbeats, complete or fail, advance.

This is where at-least-once delivery becomes exactly-once results:

1. A message names a job. A job that already succeeded (a redelivered message, a reconciler's
   re-send that raced the original) returns at once; a job that another worker holds under a
   live lease is refused by the store's claim, and the message is dropped: if that worker dies,
   its lease runs out and the reconciler sends the job again.
2. A heartbeat thread renews the lease while the stage runs, and every progress report does
   too; both carry the claim's attempt number and are refused once a newer attempt took over,
   and the superseded worker stops.
3. Stage code writes its results keyed by the job id (a policy, a rollout, a history entry) and
   the store keeps one row per key, so a stage re-run after a crash between "wrote" and
   "completed" gets its own result back instead of writing a second one. Each write carries the
   claim's attempt (`StageRun.attempt`) inside `StageRun.writing()`: the store refuses a write
   from a claim a newer attempt took over (409 `claim_lost`), and the stage stops quietly.
"""

from __future__ import annotations

import logging
import os
import socket
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from interpretrt.jobs import chain
from interpretrt.jobs.context import JobContext
from interpretrt.store import schemas as s
from interpretrt.store.errors import Conflict, NotFound, StoreError

log = logging.getLogger(__name__)

#: Seconds between two progress reports to the store (events to Redis are sent more often).
STORE_REPORT_INTERVAL_S = 0.5
EVENT_INTERVAL_S = 0.1
#: The stage name a child of each kind reports first.
#: The store's refusal of a write whose claim a newer attempt took over.
CLAIM_LOST = "claim_lost"
KIND_STAGE = {"restructure": "restructure", "train": "train", "rollout": "rollout",
              "evaluate": "evaluate"}


class StageFailed(Exception):
    """A stage failed for a reason a retry cannot fix; the message is shown to the participant."""


class Superseded(Exception):
    """A newer attempt holds the job: this worker's claim is void and it must stop."""


@dataclass
class StageRun:
    """A claimed job as its stage code sees it: the job, its parent, and `report(...)`."""

    context: JobContext
    job: s.Job
    parent: s.Job | None
    stage: str
    _last_store: float = field(default=0.0, repr=False)
    _last_event: float = field(default=0.0, repr=False)
    _fraction: float = field(default=0.0, repr=False)
    _superseded: threading.Event = field(default_factory=threading.Event, repr=False)

    @property
    def store(self):  # type: ignore[no-untyped-def]
        return self.context.store

    @property
    def superseded(self) -> bool:
        """A newer attempt claimed the job (seen by the heartbeat): this run's work is void."""
        return self._superseded.is_set()

    @property
    def attempt(self) -> int:
        """The attempt of this run's claim; the store refuses writes carrying a stale one."""
        return self.job.attempts

    @contextmanager
    def writing(self) -> Iterator[None]:
        """Around a result write that carries `attempt`: a refusal because the claim was lost
        becomes `Superseded`, which stops the stage quietly (its work was taken over)."""
        if self._superseded.is_set():
            raise Superseded(f"job {self.job.id} was claimed by a newer attempt")
        try:
            yield
        except Conflict as exc:
            if exc.code != CLAIM_LOST:
                raise
            self._superseded.set()
            raise Superseded(str(exc)) from exc

    @property
    def payload(self) -> dict[str, Any]:
        return self.job.payload

    @property
    def participant_id(self) -> int:
        if self.job.participant_id is None:
            raise StageFailed(f"job {self.job.id} names no participant")
        return self.job.participant_id

    def _overall(self, fraction: float) -> float:
        if self.parent is None:
            return fraction
        steps = list(self.parent.payload.get("steps", []))
        start, end = chain.stage_span(steps, self.stage)
        return start + (end - start) * fraction

    def report(self, fraction: float, *, stage: str | None = None, message: str | None = None,
               force: bool = False, **extra: Any) -> None:
        """Report progress in [0, 1] of the current stage (`stage` switches to the next one).

        Raises:
            Superseded: a newer attempt took the job over.
        """
        if self._superseded.is_set():
            raise Superseded(f"job {self.job.id} was claimed by a newer attempt")
        if stage is not None and stage != self.stage:
            self.stage, force = stage, True
        fraction = min(1.0, max(0.0, float(fraction)))
        self._fraction = fraction
        now = time.monotonic()
        overall = self._overall(fraction)
        if force or now - self._last_store >= STORE_REPORT_INTERVAL_S:
            self._last_store = now
            try:
                self.store.report_progress(self.job.id, fraction, stage=self.stage,
                                           message=message, attempt=self.job.attempts)
            except Conflict as exc:
                raise Superseded(str(exc)) from exc
            if self.parent is not None:
                try:
                    self.store.report_progress(self.parent.id, overall, stage=self.stage,
                                               message=message)
                except Conflict as exc:  # the chain was finished by another path
                    raise Superseded(str(exc)) from exc
        if force or now - self._last_event >= EVENT_INTERVAL_S:
            self._last_event = now
            event = {"state": "running", "stage": self.stage, "fraction": overall,
                     "stage_fraction": fraction, "message": message, **extra}
            self.context.publisher.publish(self.parent.id if self.parent else self.job.id, event)


    def heartbeat(self) -> None:
        """Renew the lease without news (a phase with no progress: loading, a cold sandbox)."""
        try:
            self.store.report_progress(self.job.id, self._fraction, stage=self.stage,
                                       attempt=self.job.attempts)
        except Conflict:
            self._superseded.set()
        except StoreError as exc:  # the store is restarting: the next beat may get through
            log.warning("heartbeat of job %s failed: %s", self.job.id, exc)


StageFn = Callable[[StageRun], dict[str, Any]]


@contextmanager
def heartbeats(run: StageRun, lease_s: float) -> Iterator[None]:
    """Renew the job's lease every third of it while the stage runs, so that the lease says
    "the worker is alive" rather than "the stage reported lately"; a killed worker takes its
    heartbeat thread with it."""
    stop = threading.Event()

    def beat() -> None:
        while not stop.wait(max(0.2, lease_s / 3)):
            run.heartbeat()

    thread = threading.Thread(target=beat, name=f"heartbeat-{run.job.id}", daemon=True)
    thread.start()
    try:
        yield
    finally:
        stop.set()
        thread.join(timeout=10)


def worker_name() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _claim(context: JobContext, job_id: str) -> tuple[s.Job, s.Job | None] | None:
    try:
        job = context.store.get_job(job_id)
    except NotFound:
        log.warning("job %s is not in the store; dropping its message", job_id)
        return None
    if job.state == "succeeded":
        if job.parent_id:  # the chain may have stalled right after this stage: move it on
            chain.advance(context, job.parent_id)
        return None
    if job.state == "failed":
        return None
    parent = context.store.get_job(job.parent_id) if job.parent_id else None
    if parent is not None and parent.state in ("succeeded", "failed"):
        return None
    try:
        job = context.store.claim_job(job_id, worker=worker_name())
    except Conflict:
        log.info("job %s is held by another worker or finished; dropping this copy", job_id)
        return None
    if parent is not None and parent.state == "queued":
        try:
            parent = context.store.claim_job(parent.id, worker=worker_name())
        except Conflict:
            parent = context.store.get_job(parent.id)
    return job, parent


def run_stage(context: JobContext, job_id: str, stage_fn: StageFn) -> dict[str, Any] | None:
    """Run `stage_fn` for the job, exactly once in effect; returns its result, or None when this
    copy of the message had nothing to do."""
    claimed = _claim(context, job_id)
    if claimed is None:
        return None
    job, parent = claimed
    run = StageRun(context, job, parent, KIND_STAGE[job.kind])
    started = time.monotonic()
    try:
        with heartbeats(run, job.lease_seconds):
            run.report(0.0, force=True, message=f"{run.stage} started")
            result = stage_fn(run)
    except Superseded:
        log.warning("job %s was taken over by a newer attempt; stopping", job_id)
        return None
    except StageFailed as exc:
        _record_failure(context, job, str(exc), retryable=False)
        return None
    except Exception as exc:
        log.exception("job %s failed in stage %s", job_id, run.stage)
        _record_failure(context, job, f"{type(exc).__name__}: {exc}", retryable=True)
        return None
    if run.superseded:  # a newer attempt owns the job: its result counts, not ours
        log.warning("job %s was taken over by a newer attempt; dropping this result", job_id)
        return None
    result = {**result, "seconds": round(time.monotonic() - started, 3)}
    context.store.complete_job(job.id, result=result, timings={run.stage: result["seconds"]})
    if parent is not None:
        chain.advance(context, parent.id)
    else:
        context.publisher.publish(job.id, {"state": "succeeded", "fraction": 1.0,
                                           "result": result})
    return result


def _record_failure(context: JobContext, job: s.Job, error: str, *, retryable: bool) -> None:
    try:
        failed = context.store.fail_job(job.id, error=error, retryable=retryable,
                                        attempt=job.attempts)
    except Conflict:
        return  # a newer attempt owns the job now
    if failed.state == "queued":  # attempts remain: straight back on the queue
        chain.send(context, failed)
        return
    if job.parent_id:
        chain.advance(context, job.parent_id)
    else:
        context.publisher.publish(job.id, {"state": "failed", "error": error})
