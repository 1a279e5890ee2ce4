"""The train-and-test chain: its plan, and moving a chain on to its next step.

A train-and-test is a parent job (kind `train_and_test`, the one the gateway shows) and one child
job per step, with ids `<parent>-<step>` (the words and the steps' table: `queues`). Each child
is claimed, run and completed by the worker of its queue; the parent holds the plan
(`payload["steps"]`), the overall progress and the steps' timings. `advance(...)` is the one
place a chain moves on, and it is idempotent: it looks at the children in plan order and
creates-and-sends the first one that has not succeeded, completes the parent when all have, and
fails it when one failed for good. It is called when the chain is created (dispatch), after
every step (stages) and for chains that look stuck (the reconciler, with the facts of its pass,
`sweep.Sweep`: then it also sends the current child again when that child was lost).
"""

from __future__ import annotations

import contextlib
import logging
from typing import Any

from interpretrt.jobs import queues
from interpretrt.jobs.context import JobContext
from interpretrt.jobs.event_stream import ProgressEvent
from interpretrt.jobs.sweep import Sweep
from interpretrt.store_api import schemas as s
from interpretrt.store_api.errors import Conflict, NotFound

log = logging.getLogger(__name__)

def child_id(parent_id: str, step: str) -> str:
    """The id of the child job running `step` (`restructure`, `train` or `test`)."""
    return f"{parent_id}-{step}"


def plan_steps(needs_restructure: bool) -> list[str]:
    """The child steps of a chain: restructure (when needed), train, test."""
    return [step.name for step in queues.STEPS
            if needs_restructure or step.name != queues.STEP["restructure"].name]


def progress_stages(steps: list[str]) -> list[str]:
    """The stage names the parent reports, in order (the test step reports two)."""
    return [name for step in steps for name, _ in queues.STEP[step].stages]


def stage_span(steps: list[str], stage: str) -> tuple[float, float]:
    """The part [start, end] of the parent's progress that `stage` fills."""
    names = progress_stages(steps)
    total = sum(queues.STAGE_WEIGHTS[name] for name in names)
    start = 0.0
    for name in names:
        width = queues.STAGE_WEIGHTS[name] / total
        if name == stage:
            return start, min(1.0, start + width)
        start += width
    raise ValueError(f"stage {stage!r} is not in the plan {names}")


def declare_queues(context: JobContext) -> None:
    """(Re)declare the three queues in Redis, whatever the connection's cache believes.

    kombu remembers per connection which queues it declared; after the broker lost its data (a
    FLUSHDB, a restart without persistence that the client did not notice) a send would find no
    binding and the message would go nowhere. The reconciler calls this before re-sending.
    """
    from kombu.entity import Exchange, Queue

    with context.celery.connection_for_write() as connection:
        channel = connection.default_channel
        for name in queues.QUEUES:
            Queue(name, Exchange(name), routing_key=name)(channel).declare()


def send(context: JobContext, job: s.Job) -> None:
    """Put a message for `job` on its queue, keyed by the job id."""
    queue = queues.KIND_QUEUE[job.kind]
    context.celery.send_task(queues.TASK_FOR_QUEUE[queue], args=[job.id], task_id=job.id,
                             queue=queue, headers={queues.JOB_HEADER: job.id})


def _get(context: JobContext, job_id: str) -> s.Job | None:
    try:
        return context.store.get_job(job_id)
    except NotFound:
        return None


def _create_child(context: JobContext, parent: s.Job, step: str) -> s.Job:
    return context.store.create_job(
        queues.STEP[step].kind, id=child_id(parent.id, step), participant_id=parent.participant_id,
        parent_id=parent.id, payload=parent.payload, lease_seconds=context.settings.lease_s,
        max_attempts=context.settings.max_attempts)


def _finish(context: JobContext, parent: s.Job, children: dict[str, s.Job]) -> None:
    result: dict[str, Any] = {}
    timings: dict[str, float] = {}
    for step, child in children.items():
        result.update(child.result or {})
        seconds = (child.result or {}).get("seconds")
        if isinstance(seconds, int | float):
            timings[step] = float(seconds)  # measured by the worker; the store adds its own
    result.pop("seconds", None)
    done = context.store.complete_job(parent.id, result=result, timings=timings)
    context.publisher.publish(ProgressEvent(job_id=parent.id, state=done.state, fraction=1.0,
                                            result=result))


def _fail(context: JobContext, parent: s.Job, child: s.Job) -> None:
    error = f"{child.kind} stage failed: {child.error or 'no reason given'}"
    try:
        failed = context.store.fail_job(parent.id, error=error, retryable=False)
    except Conflict:
        return  # already finished by another path
    context.publisher.publish(ProgressEvent(job_id=parent.id, state=failed.state, error=error))


def advance(context: JobContext, parent_id: str, *, sweep: Sweep | None = None) -> str:
    """Move the chain on; returns what it did (for the reconciler's log and the tests).

    With a `sweep` (the reconciler's pass) it also sends the current child again when the sweep
    says so: queued past its grace with no live message in Redis, or running and lost.
    """
    parent = _get(context, parent_id)
    if parent is None or parent.state in ("succeeded", "failed"):
        return "finished"
    steps: list[str] = list(parent.payload.get("steps", plan_steps(False)))
    children: dict[str, s.Job] = {}
    for step in steps:
        child = _get(context, child_id(parent.id, step))
        if child is None:
            child = _create_child(context, parent, step)
            send(context, child)
            return f"sent {child.id}"
        if child.state == "failed":
            _fail(context, parent, child)
            return f"failed at {child.id}"
        if child.state != "succeeded":
            return _maybe_resend(context, child, sweep)
        children[step] = child
    _finish(context, parent, children)
    return "completed"


def _maybe_resend(context: JobContext, child: s.Job, sweep: Sweep | None) -> str:
    if sweep is not None and sweep.resend_queued(child):
        return resend_queued(context, child)
    if sweep is not None and sweep.resend_running(child):
        return resend_stale_job(context, child)
    return f"waiting for {child.id}"


def resend_queued(context: JobContext, job: s.Job) -> str:
    """Send a queued job whose message is gone, and restart its queued clock (`requeue`), so
    that the next pass waits a whole grace before it looks again."""
    send(context, job)
    # A worker claimed it (or it finished) in between: that copy is dropped when it arrives.
    with contextlib.suppress(Conflict):
        context.store.requeue_job(job.id)
    return f"re-sent {job.id}"


def resend_stale_job(context: JobContext, job: s.Job) -> str:
    """Give a job whose worker went silent (past its lease or heartbeat window) back to the
    queue and send it again, or fail it when it has used all its attempts (a job that kills
    its worker every time must not loop).

    It is requeued before it is sent: a queued job with a message is one that later passes
    leave alone, so the loss costs one copy, not one per pass until a worker is free."""
    if job.attempts >= job.max_attempts:
        error = (f"gave up after {job.attempts} attempts: the worker stopped reporting each time "
                 "(killed, out of memory, or the machine restarted)")
        try:
            context.store.fail_job(job.id, error=error, retryable=False)
        except Conflict:
            return f"left {job.id}"
        if job.parent_id:
            advance(context, job.parent_id)
        return f"gave up on {job.id}"
    try:
        requeued = context.store.requeue_job(job.id)
    except Conflict:  # its worker beat again, or another claim landed: nothing to send
        return f"left {job.id}"
    if requeued.state != "queued":  # the store gave up on it (no attempts left)
        if job.parent_id:
            advance(context, job.parent_id)
        return f"gave up on {job.id}"
    send(context, requeued)
    return f"re-sent stale {job.id}"
