"""The frame every task runs its stage in: claim, run with heartbeats, complete or fail, advance.

This is where at-least-once delivery becomes exactly-once results:

1. A message names a job. A job that already succeeded (a redelivered message, a reconciler's
   re-send that raced the original) returns at once; a job that another worker holds under a
   live lease is refused by the store's claim, and the message is dropped: if that worker dies,
   its lease runs out and the reconciler sends the job again.
2. A heartbeat thread beats every `INTERPRET_JOBS_HEARTBEAT_INTERVAL_S` while the stage runs,
   and every progress report counts as a beat too: each renews the claim's heartbeat window (a
   few beats long: a dead worker is noticed in seconds) and its lease. Both carry the claim's
   attempt number and are refused once a newer attempt took over, and the superseded worker
   stops. A beat or report the store does not answer is skipped, not retried: the next one is.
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

from interpretrt.jobs import chain, queues
from interpretrt.jobs.context import JobContext
from interpretrt.jobs.event_stream import ProgressEvent
from interpretrt.jobs.store_client import JobStoreClient
from interpretrt.store_api import schemas as s
from interpretrt.store_api.client import StoreClient
from interpretrt.store_api.errors import Conflict, NotFound, StoreError, Unavailable

log = logging.getLogger(__name__)

#: Seconds between two progress reports to the store. The page follows a job by its events in
#: Redis (sent every `EVENT_INTERVAL_S`); the store's row is for the lease, for a page that
#: reconnects and for the experimenter, and every write there takes SQLite's write lock from
#: under the participants' reads (docs/benchmarks.md, "where a train-and-test's time goes").
STORE_REPORT_INTERVAL_S = 2.0
EVENT_INTERVAL_S = 0.1
#: The store's refusal of a write whose claim a newer attempt took over.
CLAIM_LOST = "claim_lost"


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
    _unreported: bool = field(default=False, repr=False)
    _beat_failing: bool = field(default=False, repr=False)

    @property
    def store(self) -> StoreClient:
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
        fraction = min(1.0, max(0.0, float(fraction)))
        if stage is not None and stage != self.stage:
            self.stage, force = stage, True
        else:  # within a stage the bar only moves forward, whatever order reports come in
            fraction = max(fraction, self._fraction)
        self._fraction = fraction
        now = time.monotonic()
        overall = min(1.0, self._overall(fraction))  # a float sum may pass 1 by an ulp
        if force or now - self._last_store >= STORE_REPORT_INTERVAL_S:
            self._last_store = now
            self._store_report(fraction, overall, message)
        if force or now - self._last_event >= EVENT_INTERVAL_S:
            self._last_event = now
            self.context.publisher.publish(ProgressEvent(
                job_id=self.parent.id if self.parent else self.job.id, state="running",
                stage=self.stage, fraction=overall, stage_fraction=fraction, message=message,
                **extra))

    def _store_report(self, fraction: float, overall: float, message: str | None) -> None:
        """Record progress in the store. A store that does not answer costs the report, not
        the stage: the results are written (with retries) when the stage gets there, and the
        next report or heartbeat renews the claim."""
        try:
            self.store.report_progress(self.job.id, fraction, stage=self.stage,
                                       message=message, attempt=self.job.attempts)
            if self.parent is not None:
                try:
                    self.store.report_progress(self.parent.id, overall, stage=self.stage,
                                               message=message)
                except Conflict as exc:  # the chain was finished by another path
                    raise Superseded(str(exc)) from exc
        except Conflict as exc:
            raise Superseded(str(exc)) from exc
        except Unavailable as exc:
            if not self._unreported:  # once per outage, not every half second
                log.warning("progress of job %s not recorded, the stage goes on: %s",
                            self.job.id, exc)
            self._unreported = True
            return
        if self._unreported:
            log.info("progress of job %s recorded again", self.job.id)
            self._unreported = False

    def heartbeat(self, unless_within_s: float = 0.0) -> None:
        """Renew the lease without news (a phase with no progress: loading, a cold sandbox).
        A progress report written less than `unless_within_s` ago renewed it already: then
        nothing is sent."""
        now = time.monotonic()
        if now - self._last_store < unless_within_s:
            return
        self._last_store = now
        try:
            self.store.report_progress(self.job.id, self._fraction, stage=self.stage,
                                       attempt=self.job.attempts)
        except Conflict:
            self._superseded.set()
        except StoreError as exc:  # the store is restarting: the next beat may get through
            if not self._beat_failing:  # once per outage, not every beat
                log.warning("heartbeat of job %s failed (the next beats keep trying): %s",
                            self.job.id, exc)
            self._beat_failing = True
        else:
            if self._beat_failing:
                log.info("heartbeat of job %s got through again", self.job.id)
            self._beat_failing = False


StageFn = Callable[[StageRun], dict[str, Any]]


def beat_interval_s(context: JobContext, job: s.Job) -> float:
    """Seconds between two heartbeats: the configured interval, or a third of the lease when
    heartbeats are off (the lease alone then says "the worker is alive")."""
    interval = context.settings.heartbeat_interval_s
    return interval if interval > 0 else max(0.2, job.lease_seconds / 3)


@contextmanager
def heartbeats(run: StageRun, interval_s: float) -> Iterator[None]:
    """Beat every `interval_s` while the stage runs, so that the claim says "the worker is
    alive" rather than "the stage reported lately"; a killed worker takes its heartbeat thread
    with it, and the store notices the silence after the claim's heartbeat window."""
    stop = threading.Event()

    def beat() -> None:
        while not stop.wait(interval_s):
            # within half a beat of a progress report the claim is fresh: the gap between two
            # writes stays under 1.5 beats, well inside the window of `heartbeat_misses` beats
            run.heartbeat(unless_within_s=interval_s / 2)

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
        job = _claim_with_heartbeat(context, job_id)
    except Conflict:
        log.info("job %s is held by another worker or finished; dropping this copy", job_id)
        return None
    if parent is not None and parent.state == "queued":
        try:
            parent = context.store.claim_job(parent.id, worker=worker_name())
        except Conflict:
            parent = context.store.get_job(parent.id)
    return job, parent


def _claim_with_heartbeat(context: JobContext, job_id: str) -> s.Job:
    """Claim the job, asking for the heartbeat window of the settings. (A plain `StoreClient`
    handed in by a caller cannot ask: its claim has the lease alone.)"""
    window = context.settings.heartbeat_window_s
    if window is not None and isinstance(context.store, JobStoreClient):
        return context.store.claim_job(job_id, worker=worker_name(), heartbeat_s=window)
    return context.store.claim_job(job_id, worker=worker_name())


def run_stage(context: JobContext, job_id: str, stage_fn: StageFn) -> dict[str, Any] | None:
    """Run `stage_fn` for the job, exactly once in effect; returns its result, or None when this
    copy of the message had nothing to do."""
    claimed = _claim(context, job_id)
    if claimed is None:
        return None
    job, parent = claimed
    run = StageRun(context, job, parent, queues.KIND_STAGE[job.kind])
    started = time.monotonic()
    try:
        with heartbeats(run, beat_interval_s(context, job)):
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
        context.publisher.publish(ProgressEvent(job_id=job.id, state="succeeded", fraction=1.0,
                                                result=result))
    return result


def _record_failure(context: JobContext, job: s.Job, error: str, *, retryable: bool) -> None:
    try:
        failed = context.store.fail_job(job.id, error=error, retryable=retryable,
                                        attempt=job.attempts)
    except Conflict:
        # Either a newer attempt owns the job, or this call was repeated after the store
        # applied it without answering (store_retry): then the job is back in the queue under
        # this attempt and still needs its message.
        failed = context.store.get_job(job.id)
        if not (retryable and failed.state == "queued" and failed.attempts == job.attempts):
            return
    if failed.state == "queued":  # attempts remain: straight back on the queue
        chain.send(context, failed)
        return
    if job.parent_id:
        chain.advance(context, job.parent_id)
    else:
        context.publisher.publish(ProgressEvent(job_id=job.id, state="failed", error=error))
