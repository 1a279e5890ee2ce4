"""The job state machine: the transitions a job may take and the guards that make them atomic.

    create ──> queued ──claim──> running ──complete──> succeeded   (complete again: no-op)
                 ^                 │  │
                 │   fail(retryable, attempts left)   └──fail──> failed   (fail again: no-op)
                 └─────────────────┘
                 ^                 │
                 └─requeue─────────┘  (reconciler: running past its lease or heartbeat window,
                                       attempts left; with none left requeue moves it to failed)

Every transition is one conditional `UPDATE ... WHERE state = ...` whose row count says whether
it happened, so two workers that race for a job (a redelivered Celery message, two store
replicas) cannot both win: the database, not this process, decides. A claim holds a lease of
`lease_seconds`; each progress report renews it. A claim may also ask for a heartbeat window
(`heartbeat_seconds`, a few of its worker's beats), which every report moves ahead too. A
`running` job past its lease (`deadline`) or past its heartbeat window (`heartbeat_deadline`) is
presumed lost and may be claimed again, which counts another attempt: the window notices a dead
worker in seconds, the lease stays the bound for claims that never beat.
"""

from __future__ import annotations

import json
import uuid
from datetime import datetime, timedelta
from typing import Any

from sqlalchemy import and_, or_, select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from interpretrt.input_rules import check_json_value
from interpretrt.store import protocol as protocol_rules
from interpretrt.store.models import JobRow, ParticipantRow
from interpretrt.store_api import schemas as s
from interpretrt.store_api.errors import Conflict, InvalidInput, NotFound

#: Most jobs one reconciler listing returns per group (the reconciler sweeps again).
RECONCILE_LIMIT = 500


def _json_or_422(name: str, value: Any) -> None:
    try:
        json.dumps(value, allow_nan=False)
    except ValueError as exc:
        raise InvalidInput(f"{name} holds NaN or infinity; send finite numbers") from exc
    try:
        check_json_value(value)
    except ValueError as exc:  # nested too deeply, or a string PostgreSQL cannot hold
        raise InvalidInput(f"{name}: {exc}") from exc


def load(session: Session, job_id: str) -> JobRow:
    row = session.get(JobRow, job_id, populate_existing=True)
    if row is None:
        raise NotFound(f"no job with id {job_id!r}", code="job_not_found")
    return row


def lost(now: datetime) -> Any:
    """The SQL condition of a running job whose worker is presumed dead: past its lease or past
    its heartbeat window (NULL for a claim without heartbeats, which never matches)."""
    return and_(JobRow.state == "running",
                or_(JobRow.deadline < now, JobRow.heartbeat_deadline < now))


def _is_lost(row: JobRow, now: datetime) -> bool:
    """`lost(now)` for a row already loaded."""
    return row.state == "running" and any(
        moment is not None and moment < now for moment in (row.deadline, row.heartbeat_deadline))


def _heartbeat_deadline(row: JobRow, now: datetime) -> datetime | None:
    if row.heartbeat_seconds is None:
        return None
    return now + timedelta(seconds=row.heartbeat_seconds)


def _guarded_update(session: Session, job_id: str, guard: Any, **values: Any) -> bool:
    """Apply `values` to the job if `guard` holds; True if the row changed."""
    result = session.execute(
        update(JobRow).where(JobRow.id == job_id, guard).values(**values)
        .execution_options(synchronize_session=False))
    return bool(result.rowcount)  # type: ignore[attr-defined]  # an UPDATE gives a CursorResult


def _closed_timings(row: JobRow, now: datetime) -> dict[str, float]:
    """The stage timings with the current stage's elapsed time added."""
    timings = dict(row.stage_timings or {})
    if row.stage is not None and row.stage_started_at is not None:
        elapsed = max(0.0, (now - row.stage_started_at).total_seconds())
        timings[row.stage] = round(timings.get(row.stage, 0.0) + elapsed, 6)
    return timings


def _refusal(row: JobRow, wanted: str) -> Conflict:
    details = {"state": row.state, "worker": row.worker, "attempts": row.attempts,
               "deadline": row.deadline.isoformat() if row.deadline else None,
               "heartbeat_deadline": (row.heartbeat_deadline.isoformat()
                                      if row.heartbeat_deadline else None)}
    if row.state == "running":
        beat = (f", heartbeat due by {details['heartbeat_deadline']}"
                if row.heartbeat_deadline else "")
        return Conflict(f"job {row.id} is running on {row.worker} (attempt {row.attempts}, "
                        f"lease until {details['deadline']}{beat}); it cannot {wanted}",
                        code="job_running", details=details)
    if row.state in ("succeeded", "failed"):
        return Conflict(f"job {row.id} has {row.state}; it cannot {wanted}",
                        code="job_finished", details=details)
    return Conflict(f"job {row.id} is queued and not claimed; claim it before you {wanted}",
                    code="job_not_running", details=details)


#: Jobs a participant starts while teaching (an evaluation runs after the submission too).
TEACHING_KINDS = ("restructure", "train", "train_and_test", "rollout")
_TEACHING_WORDS = {"restructure": "restructuring the agent", "train": "training",
                   "train_and_test": "training", "rollout": "testing the agent"}


def create(session: Session, body: s.JobCreate, now: datetime) -> tuple[JobRow, bool]:
    """A new `queued` job, or the existing one with the same id (idempotent create)."""
    _json_or_422("payload", body.payload)
    if body.id is not None:
        existing = session.get(JobRow, body.id)
        if existing is not None:
            return _same_job(existing, body), False
    participant = (session.get(ParticipantRow, body.participant_id)
                   if body.participant_id is not None else None)
    if body.participant_id is not None and participant is None:
        raise InvalidInput(f"no participant with id {body.participant_id}",
                           code="unknown_participant")
    if participant is not None and body.parent_id is None and body.kind in TEACHING_KINDS:
        protocol_rules.require_teaching(participant, _TEACHING_WORDS[body.kind])
    if body.parent_id is not None and session.get(JobRow, body.parent_id) is None:
        raise InvalidInput(f"no parent job with id {body.parent_id!r}", code="unknown_parent")
    row = JobRow(id=body.id or str(uuid.uuid4()), kind=body.kind, state="queued",
                 participant_id=body.participant_id, parent_id=body.parent_id,
                 payload=body.payload, stage_timings={}, attempts=0,
                 max_attempts=body.max_attempts, lease_seconds=body.lease_seconds,
                 progress=0.0, retryable=False, resends=0, created_at=now, queued_at=now)
    try:
        with session.begin_nested():
            session.add(row)
    except IntegrityError:
        existing = session.get(JobRow, body.id) if body.id is not None else None
        if existing is not None:  # a concurrent create with the same id got there first
            return _same_job(existing, body), False
        active = _active_train_and_test(session, body)
        if active is None:
            raise
        raise Conflict(f"participant {body.participant_id} already has train-and-test "
                       f"{active.id} ({active.state}); wait for it to finish before starting "
                       "another", code="job_active", details={"job_id": active.id}) from None
    if participant is not None and body.parent_id is None:
        protocol_rules.log_event(session, participant.id, f"{body.kind}_requested",
                                 job_id=row.id)
    return row, True


def _active_train_and_test(session: Session, body: s.JobCreate) -> JobRow | None:
    """The job that `uq_jobs_one_active_train_and_test` says blocks this create, if any."""
    if body.kind != "train_and_test" or body.participant_id is None:
        return None
    return session.scalars(select(JobRow).where(
        JobRow.participant_id == body.participant_id, JobRow.kind == "train_and_test",
        JobRow.state.in_(("queued", "running")))).first()


def _same_job(existing: JobRow, body: s.JobCreate) -> JobRow:
    if existing.kind != body.kind or existing.participant_id != body.participant_id:
        raise Conflict(f"job id {existing.id!r} is taken by a {existing.kind} job of participant "
                       f"{existing.participant_id}; choose another id", code="job_id_taken")
    return existing


def claim(session: Session, job_id: str, worker: str, now: datetime,
          heartbeat_s: float | None = None) -> JobRow:
    """`queued` (or lost) -> `running` under a new attempt. `heartbeat_s`: the window after
    which the claim is lost unless a report renewed it (None: the lease alone)."""
    row = load(session, job_id)
    claimable = or_(JobRow.state == "queued", lost(now))
    won = _guarded_update(
        session, job_id, and_(claimable, JobRow.attempts < JobRow.max_attempts),
        state="running", attempts=JobRow.attempts + 1, worker=worker, started_at=now,
        deadline=now + timedelta(seconds=row.lease_seconds), heartbeat_seconds=heartbeat_s,
        heartbeat_deadline=None if heartbeat_s is None else now + timedelta(seconds=heartbeat_s),
        stage=None, stage_started_at=None, message=None, progress=0.0)
    row = load(session, job_id)
    if won:
        return row
    if row.state in ("queued", "running") and row.attempts >= row.max_attempts and (
            row.state == "queued" or _is_lost(row, now)):
        raise Conflict(f"job {job_id} used all {row.max_attempts} attempts; the reconciler "
                       "marks it failed", code="attempts_exhausted")
    raise _refusal(row, "be claimed")


def progress(session: Session, job_id: str, body: s.JobProgress, now: datetime) -> JobRow:
    row = load(session, job_id)
    if row.state != "running":
        raise _refusal(row, "report progress")
    if body.attempt is not None and body.attempt != row.attempts:
        raise Conflict(f"attempt {body.attempt} of job {job_id} was superseded by attempt "
                       f"{row.attempts}; stop working on it", code="stale_attempt")
    # A report is also a heartbeat: it renews the lease and the heartbeat window.
    values: dict[str, Any] = {"progress": body.fraction,
                              "deadline": now + timedelta(seconds=row.lease_seconds),
                              "heartbeat_deadline": _heartbeat_deadline(row, now)}
    if body.message is not None:
        values["message"] = body.message
    if body.stage is not None and body.stage != row.stage:
        values.update(stage=body.stage, stage_started_at=now,
                      stage_timings=_closed_timings(row, now))
    guard = and_(JobRow.state == "running", JobRow.attempts == row.attempts)
    if not _guarded_update(session, job_id, guard, **values):
        raise _refusal(load(session, job_id), "report progress")
    return load(session, job_id)


def complete(session: Session, job_id: str, body: s.JobComplete, now: datetime) -> JobRow:
    _json_or_422("result", body.result)
    _json_or_422("timings", body.timings)
    row = load(session, job_id)
    if row.state == "succeeded":
        return row  # completing twice is a no-op: the first result stands
    if row.state != "running":
        raise _refusal(row, "complete")
    timings = _closed_timings(row, now) | body.timings
    if _guarded_update(session, job_id, JobRow.state == "running", state="succeeded",
                       result=body.result, progress=1.0, finished_at=now, deadline=None,
                       heartbeat_deadline=None, stage_timings=timings,
                       stage_started_at=None, error=None):
        return load(session, job_id)
    row = load(session, job_id)
    if row.state == "succeeded":
        return row
    raise _refusal(row, "complete")


def fail(session: Session, job_id: str, body: s.JobFail, now: datetime) -> JobRow:
    row = load(session, job_id)
    if row.state == "failed":
        return row  # failing twice is a no-op
    if row.state != "running":
        raise _refusal(row, "fail")
    if body.attempt is not None and body.attempt != row.attempts:
        raise Conflict(f"attempt {body.attempt} of job {job_id} was superseded by attempt "
                       f"{row.attempts}", code="stale_attempt")
    retry = body.retryable and row.attempts < row.max_attempts
    values: dict[str, Any] = {"error": body.error, "retryable": body.retryable,
                              "stage_timings": _closed_timings(row, now),
                              "stage_started_at": None, "deadline": None,
                              "heartbeat_deadline": None}
    if retry:
        values.update(state="queued", queued_at=now, worker=None)
    else:
        values.update(state="failed", finished_at=now)
    guard = and_(JobRow.state == "running", JobRow.attempts == row.attempts)
    if not _guarded_update(session, job_id, guard, **values):
        raise _refusal(load(session, job_id), "fail")
    return load(session, job_id)


def requeue(session: Session, job_id: str, now: datetime) -> JobRow:
    """The reconciler sent the job again: reset its queued clock, or give a lost job back."""
    row = load(session, job_id)
    if row.state == "queued":
        _guarded_update(session, job_id, JobRow.state == "queued", queued_at=now,
                        resends=JobRow.resends + 1)
        return load(session, job_id)
    if _is_lost(row, now):
        if row.attempts >= row.max_attempts:
            values: dict[str, Any] = {
                "state": "failed", "finished_at": now, "retryable": False, "deadline": None,
                "heartbeat_deadline": None,
                "error": f"the worker was lost on all {row.attempts} attempts (no progress "
                         f"within the {row.lease_seconds:g} s lease or its heartbeat window); "
                         "gave up"}
        else:
            values = {"state": "queued", "queued_at": now, "worker": None, "deadline": None,
                      "heartbeat_deadline": None, "resends": JobRow.resends + 1}
        # Guarded by the attempt too: a claim that lands in between is not given back.
        guard = and_(lost(now), JobRow.attempts == row.attempts)
        if _guarded_update(session, job_id, guard, **values):
            return load(session, job_id)
        row = load(session, job_id)
    raise _refusal(row, "be sent again")


def reconcile(session: Session, queued_older_than_s: float,
              now: datetime) -> tuple[list[JobRow], list[JobRow]]:
    running = session.scalars(
        select(JobRow).where(lost(now)).order_by(JobRow.deadline).limit(RECONCILE_LIMIT)).all()
    cutoff = now - timedelta(seconds=queued_older_than_s)
    queued = session.scalars(
        select(JobRow).where(JobRow.state == "queued", JobRow.queued_at < cutoff)
        .order_by(JobRow.queued_at).limit(RECONCILE_LIMIT)).all()
    return list(running), list(queued)
