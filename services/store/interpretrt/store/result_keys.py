"""What makes a worker's result writes idempotent: its claim is checked, and its row is keyed.

A stage's write (a policy, a rollout, a history entry) names the job that produced it and the
attempt of the claim it runs under. `check_claim` refuses the write (409 `claim_lost`) unless that
attempt still holds the running job; it locks the job's row (PostgreSQL `FOR UPDATE`; on SQLite
the write transaction already holds the database), so a claim cannot slip in between the check
and the insert. `insert_once` adds the row unless one with the same key exists, in which case
that one is the answer: a retried stage converges on its first result.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from interpretrt.store.models import Base, JobRow
from interpretrt.store_api.errors import Conflict, InvalidInput

RowT = TypeVar("RowT", bound=Base)


def check_claim(session: Session, job_id: str | None, attempt: int | None) -> None:
    """Refuse a write from a claim that is no longer the job's current one."""
    if attempt is None:
        return
    if job_id is None:
        raise InvalidInput("attempt was sent without job_id; send the job_id of the claim",
                           code="invalid_input")
    job = session.scalars(select(JobRow).where(JobRow.id == job_id).with_for_update()
                          .execution_options(populate_existing=True)).first()
    if job is None:
        raise InvalidInput(f"no job with id {job_id!r}; send the id of the job that produced "
                           "this record, or leave job_id out", code="unknown_job")
    if job.state != "running" or job.attempts != attempt:
        raise Conflict(f"attempt {attempt} of job {job_id} no longer holds it (the job is "
                       f"{job.state}, attempt {job.attempts}); the write was refused and this "
                       "worker should stop", code="claim_lost",
                       details={"state": job.state, "attempts": job.attempts})


def insert_once(session: Session, row: RowT,
                existing: Callable[[], RowT | None]) -> tuple[RowT, bool]:
    """Add `row` unless `existing()` finds the row with its key; (row, created)."""
    found = existing()
    if found is not None:
        return found, False
    try:
        with session.begin_nested():
            session.add(row)
    except IntegrityError:  # a concurrent write with the same key got there first
        found = existing()
        if found is None:
            raise
        return found, False
    return row, True
