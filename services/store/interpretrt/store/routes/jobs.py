"""The job routes the workers, the reconciler and the gateway call (see `job_states`)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Response, status
from sqlalchemy import select

from interpretrt.store import job_states
from interpretrt.store.deps import DbDep, JobIdPath
from interpretrt.store.models import JobRow, utcnow
from interpretrt.store.views import job_view
from interpretrt.store_api import schemas as s

router = APIRouter(prefix="/jobs")


@router.post("", status_code=status.HTTP_201_CREATED)
def create_job(body: s.JobCreate, db: DbDep, response: Response) -> s.Job:
    with db.transaction() as session:
        row, created = job_states.create(session, body, utcnow())
        if not created:
            response.status_code = status.HTTP_200_OK
        session.flush()
        return job_view(row)


@router.get("")
def list_jobs(db: DbDep, state: s.JobState | None = None, kind: s.JobKind | None = None,
              participant_id: Annotated[int | None, Query(ge=1, le=s.MAX_ROW_ID)] = None,
              parent_id: Annotated[str | None, Query(max_length=s.MAX_JOB_ID_CHARS,
                                                     pattern=s.JOB_ID_PATTERN)] = None,
              limit: Annotated[int, Query(ge=1, le=1000)] = 100) -> list[s.Job]:
    query = select(JobRow)
    if state is not None:
        query = query.where(JobRow.state == state)
    if kind is not None:
        query = query.where(JobRow.kind == kind)
    if participant_id is not None:
        query = query.where(JobRow.participant_id == participant_id)
    if parent_id is not None:
        query = query.where(JobRow.parent_id == parent_id)
    with db.read() as session:
        rows = session.scalars(query.order_by(JobRow.created_at.desc()).limit(limit))
        return [job_view(row) for row in rows]


@router.get("/reconcile")
def reconcile_listing(db: DbDep, queued_older_than_s: Annotated[float, Query(ge=0, le=1e9)] = 60.0
                      ) -> s.ReconcileListing:
    with db.read() as session:
        running, queued = job_states.reconcile(session, queued_older_than_s, utcnow())
        return s.ReconcileListing(running_past_deadline=[job_view(r) for r in running],
                                  queued_too_long=[job_view(r) for r in queued])


@router.get("/{job_id}")
def get_job(job_id: JobIdPath, db: DbDep) -> s.Job:
    with db.read() as session:
        return job_view(job_states.load(session, job_id))


#: Longest heartbeat window a claim may ask for: beyond it the lease is the better tool.
MAX_HEARTBEAT_S = 3600.0


@router.post("/{job_id}/claim")
def claim_job(job_id: JobIdPath, body: s.JobClaim, db: DbDep,
              heartbeat_s: Annotated[float | None, Query(gt=0, le=MAX_HEARTBEAT_S)] = None
              ) -> s.Job:
    """Claim the job; `heartbeat_s` asks for a heartbeat window (the claim is lost after that
    many seconds without a progress report, even within its lease)."""
    with db.transaction() as session:
        return job_view(job_states.claim(session, job_id, body.worker, utcnow(), heartbeat_s))


@router.post("/{job_id}/progress")
def report_progress(job_id: JobIdPath, body: s.JobProgress, db: DbDep) -> s.Job:
    with db.transaction() as session:
        return job_view(job_states.progress(session, job_id, body, utcnow()))


@router.post("/{job_id}/complete")
def complete_job(job_id: JobIdPath, body: s.JobComplete, db: DbDep) -> s.Job:
    with db.transaction() as session:
        return job_view(job_states.complete(session, job_id, body, utcnow()))


@router.post("/{job_id}/fail")
def fail_job(job_id: JobIdPath, body: s.JobFail, db: DbDep) -> s.Job:
    with db.transaction() as session:
        return job_view(job_states.fail(session, job_id, body, utcnow()))


@router.post("/{job_id}/requeue")
def requeue_job(job_id: JobIdPath, db: DbDep) -> s.Job:
    with db.transaction() as session:
        return job_view(job_states.requeue(session, job_id, utcnow()))
