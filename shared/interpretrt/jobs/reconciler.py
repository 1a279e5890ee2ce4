"""The reconciler: finds jobs the system forgot and sends them again.

Three ways a job gets forgotten: its worker died while running it (its heartbeats stop, and the
store lists it as running past its heartbeat window or lease), its message vanished while it was
queued (Redis restarted without persistence, a flush), or its worker died after receiving the
message and before claiming the job (the job stays queued, the message sits unacknowledged in
Redis for its 2-hour visibility timeout). One pass asks the store for the lost and long-queued
jobs, looks at what Redis holds, and re-sends each forgotten job once (`sweep`); train-and-test
chains are moved on by `chain.advance`, which also catches a chain that stopped between two
stages. Re-sending is always safe: a worker claims a job before it works on it, so a copy that
turns out not to be needed is dropped.

Run it as `interpret reconcile` (one pass) or `interpret reconcile --loop`; `interpret up` runs
the loop in its own process. No celery beat: a plain loop is enough.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass, field
from pathlib import Path

from interpretrt.jobs import chain, queues
from interpretrt.jobs.broker_inspection import inspect_broker
from interpretrt.jobs.context import JobContext
from interpretrt.jobs.sweep import LostJobs, Sweep
from interpretrt.store_api import schemas as s
from interpretrt.store_api.client import StoreClientSettings
from interpretrt.store_api.errors import NotFound, StoreError

log = logging.getLogger(__name__)


@dataclass
class ReconcilePass:
    """What one pass did, as `job id -> action` lines."""

    actions: dict[str, str] = field(default_factory=dict)

    @property
    def resent(self) -> list[str]:
        return [job for job, action in self.actions.items() if action.startswith("re-sent")
                or action.startswith("sent")]


def _standalone(context: JobContext, listed: s.Job, sweep: Sweep) -> str:
    try:  # read again: the listing is a moment old, and a worker may have claimed it since
        job = context.store.get_job(listed.id)
    except NotFound:
        return "gone"
    if sweep.resend_running(job):
        return chain.resend_stale_job(context, job)
    if sweep.resend_queued(job):
        return chain.resend_queued(context, job)
    if job.state == "running":
        return f"waiting for {job.id}"  # its worker has until the confirmation to beat again
    return "in broker" if job.state == "queued" else job.state


def confirm_s(context: JobContext) -> float:
    """How long a job only past its heartbeat window stays listed before it is taken back:
    two heartbeats, so that its worker had two chances to renew the claim once the store
    answered this reconciler (`sweep.LostJobs`)."""
    return 2 * context.settings.heartbeat_interval_s


def reconcile_once(context: JobContext, lost_jobs: LostJobs | None = None) -> ReconcilePass:
    """One pass over the store's lost and long-queued jobs and the running chains. Without
    `lost_jobs` (one pass on its own) every job the store lists as lost is taken back."""
    report = ReconcilePass()
    chain.declare_queues(context)
    grace = context.settings.queued_grace_s
    listing = context.store.reconcile_listing(queued_older_than_s=grace)
    broker = inspect_broker(context.redis, context.settings.key_prefix)
    listed_lost = listing.running_past_deadline
    lost = (lost_jobs.confirm(listed_lost) if lost_jobs is not None
            else frozenset(job.id for job in listed_lost))
    sweep = Sweep(grace, lost, broker)
    parents: set[str] = set()
    for job in [*listed_lost, *listing.queued_too_long]:
        if job.kind == queues.KIND_TRAIN_AND_TEST:
            parents.add(job.id)
        elif job.parent_id:
            parents.add(job.parent_id)
        else:
            report.actions[job.id] = _standalone(context, job, sweep)
    running = context.store.list_jobs(state="running", kind=queues.KIND_TRAIN_AND_TEST,
                                      limit=1000)
    parents.update(job.id for job in running)
    for parent_id in sorted(parents):
        report.actions[parent_id] = chain.advance(context, parent_id, sweep=sweep)
    for job_id, action in report.actions.items():
        if not action.startswith("waiting") and action != "in broker":
            log.info("reconciler: %s: %s", job_id, action)
    for job in listed_lost:
        if job.id not in lost:
            log.info("reconciler: %s missed its heartbeats; sent again unless it beats within "
                     "%.1f s", job.id, confirm_s(context))
    return report


def run_loop(context: JobContext, stop: threading.Event | None = None,
             interval_s: float | None = None) -> None:
    """Reconcile every `interval_s` seconds until `stop` is set; a failed pass is logged and
    the next one tried (the store or Redis may be restarting). While a job waits for its
    confirmation as lost, the next pass comes after the confirmation time instead."""
    stop = stop or threading.Event()
    interval = interval_s or context.settings.reconcile_interval_s
    lost_jobs = LostJobs(confirm_s(context))
    while not stop.is_set():
        try:
            reconcile_once(context, lost_jobs)
            if context.settings.heartbeat_file:
                Path(context.settings.heartbeat_file).touch()
        except (StoreError, OSError) as exc:
            log.warning("reconciler pass failed (will retry): %s", exc)
        except Exception:
            log.exception("reconciler pass failed (will retry)")
        soon = lost_jobs.unconfirmed and lost_jobs.confirm_s > 0
        stop.wait(min(interval, lost_jobs.confirm_s) if soon else interval)


def main() -> None:
    """`python -m interpretrt.jobs.reconciler`: the loop, until SIGTERM or Ctrl-C."""
    import signal

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    context = JobContext.create()
    log.info("reconciler: every %.0f s against %s", context.settings.reconcile_interval_s,
             StoreClientSettings().url)
    try:
        run_loop(context, stop)
    finally:
        context.close()


if __name__ == "__main__":
    main()
