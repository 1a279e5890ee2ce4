"""Submitting work: what the gateway (or a test, or the CLI) calls to start a job.

    context = JobContext.create()                       # INTERPRET_JOBS_* settings
    job = submit_train_and_test(context, participant_id=7)
    # poll: context.store.get_job(job.id); stream: subscribe to events.job_channel(prefix, job.id)

Every submit first writes the job to the store, then sends its message: a job is never only in
Redis. Submitting again with the same `job_id` (an idempotency key from the client) returns the
job already created instead of starting a second one.
"""

from __future__ import annotations

import logging
import uuid
from collections.abc import Callable
from typing import Any

import kombu.exceptions
import redis

from interpretrt.jobs import chain, queues
from interpretrt.jobs.context import JobContext
from interpretrt.store_api import schemas as s
from interpretrt.store_api.errors import Conflict

log = logging.getLogger(__name__)

#: The job states in which a participant's train-and-test is still in flight.
ACTIVE_STATES: tuple[s.JobState, ...] = ("queued", "running")


class JobAlreadyActive(Conflict):
    """The participant has a train-and-test in flight; wait for it (or watch it) instead."""


class QueueUnavailable(Exception):
    """The job queue (Redis) does not answer, so nothing was created: try again shortly."""


#: What a broker that does not answer raises, from redis-py and from kombu's publish.
BROKER_ERRORS: tuple[type[BaseException], ...] = (redis.RedisError, OSError,
                                                  kombu.exceptions.OperationalError)


def require_queue(context: JobContext) -> None:
    """`QueueUnavailable` unless Redis answers a ping: checked before a job is written, so a
    submit while the broker is down leaves nothing behind."""
    try:
        context.redis.ping()
    except BROKER_ERRORS as exc:
        raise QueueUnavailable(f"the job queue (Redis at {context.settings.redis_url}) does "
                               f"not answer ({exc}); nothing was started: try again in a "
                               "moment") from None


def _send_or_leave_queued(action: Callable[[], object], job_id: str) -> None:
    """Send a stored job's message; if the broker fails in between, the job stays `queued` in
    the store, whole, and the reconciler sends it when the queue is back."""
    try:
        action()
    except BROKER_ERRORS as exc:
        log.warning("job %s is stored but its message was not sent (%s); the reconciler will "
                    "send it", job_id, exc)


def new_job_id() -> str:
    """A fresh job id (also the Celery task id): 32 hex digits."""
    return uuid.uuid4().hex


def used_instruction_texts(context: JobContext, participant_id: int) -> list[str]:
    """The participant's instructions marked used, in their order."""
    items = context.store.list_instructions(participant_id, used=True)
    return [item.text for item in sorted(items, key=lambda item: item.position)]


def needs_restructure(agent: s.Agent, instructions: list[str]) -> bool:
    """A structured agent restructures when it has no structure yet or its used instruction set
    changed since the structure was made; otherwise the current structure is reused."""
    if agent.kind != "structured":
        return False
    if not agent.structure:
        return True
    return list(agent.structure.get("instructions") or []) != instructions


def _active_train_and_test(context: JobContext, participant_id: int) -> s.Job | None:
    for state in ACTIVE_STATES:
        jobs = context.store.list_jobs(state=state, kind=queues.KIND_TRAIN_AND_TEST,
                                       participant_id=participant_id, limit=1)
        if jobs:
            return jobs[0]
    return None


def submit_train_and_test(context: JobContext, participant_id: int, *,
                          job_id: str | None = None, n_batches: int | None = None,
                          track_seed: int | None = None,
                          max_steps: int | None = None,
                          finetune: bool | None = None) -> s.Job:
    """Start a train-and-test for the participant: restructure if the used instructions changed
    (structured agents only), train on the used demonstrations, drive the nominal test, add a
    history entry. Returns the parent job (queued).

    `finetune` (structured agents only): tune the trained structure in the simulator too
    (InterPReT+); None takes the participant's study protocol's `finetune` (off by default).

    Raises:
        JobAlreadyActive: a train-and-test of this participant is queued or running.
        interpretrt.store_api.errors.NotFound: no such participant.
        QueueUnavailable: Redis does not answer (nothing was created).
    """
    if job_id is not None:
        existing = _existing(context, job_id)
        if existing is not None:
            return existing
    require_queue(context)
    active = _active_train_and_test(context, participant_id)
    if active is not None:
        raise JobAlreadyActive(
            f"participant {participant_id} already has train-and-test {active.id} "
            f"({active.state}); wait for it to finish before starting another",
            details={"job_id": active.id})
    agent = context.store.get_agent(participant_id)
    instructions = used_instruction_texts(context, participant_id) \
        if agent.kind == "structured" else []
    steps = chain.plan_steps(needs_restructure(agent, instructions))
    payload: dict[str, Any] = {
        "steps": steps,
        "policy_kind": "structured" if agent.kind == "structured" else "mlp",
        "instructions": instructions,
        "n_batches": n_batches or context.settings.train_batches,
        "track_seed": track_seed,
        "max_steps": max_steps or context.settings.rollout_max_steps,
    }
    if agent.kind == "structured":
        payload["finetune"] = (_protocol_finetunes(context, participant_id) if finetune is None
                               else bool(finetune))
    try:
        parent = context.store.create_job(
            queues.KIND_TRAIN_AND_TEST, id=job_id or new_job_id(), participant_id=participant_id,
            payload=payload, lease_seconds=context.settings.visibility_timeout_s,
            max_attempts=context.settings.max_attempts)
    except Conflict as exc:
        if exc.code != "job_active":
            raise
        # Another submit got in between the check above and this create: the store's index
        # lets exactly one of them through.
        raise JobAlreadyActive(exc.message, details=exc.details) from None
    _send_or_leave_queued(lambda: chain.advance(context, parent.id), parent.id)
    return context.store.get_job(parent.id)


def _protocol_finetunes(context: JobContext, participant_id: int) -> bool:
    """Whether the participant's study runs InterPReT+ (its protocol's `finetune`)."""
    participant = context.store.get_participant(participant_id)
    protocol = context.store.get_study(participant.study_id).protocol
    return bool(protocol is not None and protocol.finetune)


def submit_evaluation(context: JobContext, participant_id: int, policy_id: int, *,
                      profile: str = "paper", job_id: str | None = None,
                      bonus_starts: int = 0, require: bool = True) -> s.Job:
    """Run the evaluation suite (`interpretrt.carracing.suite`) on one of the participant's
    policies and store its results. With `bonus_starts`, first drive the policy from rest at
    that many positions of the training track the participant never started from, and record
    the average speed as the submission's bonus evaluation. `require=False` stores the job
    even while the queue is down (it is sent when the queue is back): a submission's
    evaluation must not be lost because Redis blinked."""
    payload: dict[str, Any] = {"policy_id": policy_id, "profile": profile}
    if bonus_starts:
        payload["bonus_starts"] = bonus_starts
    return _create_and_send(context, queues.KIND_EVALUATE, participant_id, job_id, payload,
                            require=require)


def _existing(context: JobContext, job_id: str) -> s.Job | None:
    from interpretrt.store_api.errors import NotFound

    try:
        return context.store.get_job(job_id)
    except NotFound:
        return None


def _create_and_send(context: JobContext, kind: s.JobKind, participant_id: int,
                     job_id: str | None, payload: dict[str, Any], *,
                     require: bool = True) -> s.Job:
    if require:
        require_queue(context)
    job = context.store.create_job(kind, id=job_id or new_job_id(),
                                   participant_id=participant_id, payload=payload,
                                   lease_seconds=context.settings.lease_s,
                                   max_attempts=context.settings.max_attempts)
    if job.state == "queued":
        _send_or_leave_queued(lambda: chain.send(context, job), job.id)
    return job
