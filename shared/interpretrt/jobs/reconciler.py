"""The reconciler: finds jobs the system forgot and sends them again.

Two ways a job gets forgotten: its worker died while running it (the lease stops being renewed,
the store lists it as running past its deadline), or its message vanished while it was queued
(Redis restarted without persistence, a flush). One pass asks the store for both lists, looks at
what Redis holds, and re-sends; train-and-test chains are moved on by `chain.advance`, which also
catches a chain that stopped between two stages. Re-sending is always safe: a worker claims a
job before it works on it, so a copy that turns out not to be needed is dropped.

Run it as `interpret reconcile` (one pass) or `interpret reconcile --loop`; `interpret up` runs
the loop in its own process. No celery beat: a plain loop is enough.
"""

from __future__ import annotations

import logging
import threading
from dataclasses import dataclass, field
from pathlib import Path

from interpretrt.jobs import chain, queues
from interpretrt.jobs.broker_inspection import jobs_in_broker
from interpretrt.jobs.context import JobContext
from interpretrt.store import schemas as s
from interpretrt.store.errors import StoreError

log = logging.getLogger(__name__)


@dataclass
class ReconcilePass:
    """What one pass did, as `job id -> action` lines."""

    actions: dict[str, str] = field(default_factory=dict)

    @property
    def resent(self) -> list[str]:
        return [job for job, action in self.actions.items() if action.startswith("re-sent")
                or action.startswith("sent")]


def _standalone(context: JobContext, job: s.Job, in_broker: set[str]) -> str:
    if job.state == "running":
        return chain.resend_stale_job(context, job)
    if job.id in in_broker:
        return "in broker"
    chain.send(context, job)
    context.store.requeue_job(job.id)
    return f"re-sent {job.id}"


def reconcile_once(context: JobContext) -> ReconcilePass:
    """One pass over the store's stale and long-queued jobs and the running chains."""
    report = ReconcilePass()
    chain.declare_queues(context)
    listing = context.store.reconcile_listing(queued_older_than_s=context.settings.queued_grace_s)
    in_broker = jobs_in_broker(context.redis, context.settings.key_prefix)
    parents: set[str] = set()
    for job in [*listing.running_past_deadline, *listing.queued_too_long]:
        if job.kind == queues.KIND_TRAIN_AND_TEST:
            parents.add(job.id)
        elif job.parent_id:
            parents.add(job.parent_id)
        else:
            report.actions[job.id] = _standalone(context, job, in_broker)
    running = context.store.list_jobs(state="running", kind=queues.KIND_TRAIN_AND_TEST,
                                      limit=1000)
    parents.update(job.id for job in running)
    for parent_id in sorted(parents):
        report.actions[parent_id] = chain.advance(context, parent_id, resend_stale=True,
                                                  in_broker=in_broker)
    for job_id, action in report.actions.items():
        if not action.startswith("waiting") and action != "in broker":
            log.info("reconciler: %s: %s", job_id, action)
    return report


def run_loop(context: JobContext, stop: threading.Event | None = None,
             interval_s: float | None = None) -> None:
    """Reconcile every `interval_s` seconds until `stop` is set; a failed pass is logged and
    the next one tried (the store or Redis may be restarting)."""
    stop = stop or threading.Event()
    interval = interval_s or context.settings.reconcile_interval_s
    while not stop.is_set():
        try:
            reconcile_once(context)
            if context.settings.heartbeat_file:
                Path(context.settings.heartbeat_file).touch()
        except (StoreError, OSError) as exc:
            log.warning("reconciler pass failed (will retry): %s", exc)
        except Exception:
            log.exception("reconciler pass failed (will retry)")
        stop.wait(interval)


def main() -> None:
    """`python -m interpretrt.jobs.reconciler`: the loop, until SIGTERM or Ctrl-C."""
    import signal

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    context = JobContext.create()
    log.info("reconciler: every %.0f s against %s", context.settings.reconcile_interval_s,
             context.settings.store_url)
    try:
        run_loop(context, stop)
    finally:
        context.close()


if __name__ == "__main__":
    main()
