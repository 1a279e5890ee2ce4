"""The experimenter's live view of a study, and the job queue of the deployment.

Everything here only reads the store. The overview asks the store five questions per
participant (where they stand in the protocol, instructions, demonstrations, history, jobs), all
in flight at once under a small cap (`study_reads.gather_capped`), since the store lists those
rows per participant. The exports are `routes.study_exports`, one participant's whole record is
`routes.participant_detail`.
"""

from __future__ import annotations

import asyncio
from datetime import UTC, datetime
from functools import partial

from fastapi import APIRouter, Query, Request
from pydantic import BaseModel

from interpretrt.gateway.auth import ExperimenterDep
from interpretrt.gateway.errors import ERROR_RESPONSES
from interpretrt.gateway.path_params import RecordId
from interpretrt.gateway.state import GatewayState, get_state
from interpretrt.gateway.study_reads import gather_capped, no_rows, study_and_participants
from interpretrt.store_api import protocol_schemas as p
from interpretrt.store_api import schemas as store

router = APIRouter(prefix="/admin", tags=["experimenter"], responses=ERROR_RESPONSES)

ACTIVE_STATES = ("queued", "running")


# --- schemas --------------------------------------------------------------------------------


class CurrentJob(BaseModel):
    id: str
    kind: store.JobKind
    state: store.JobState
    stage: str | None
    progress: float


class PracticeProgress(BaseModel):
    #: False when the study turned the practice off (the participant skips it).
    required: bool
    attempts: int
    passes_in_row: int
    passes_needed: int
    max_attempts: int
    #: The gate is met (passes in a row, or the attempts ran out).
    done: bool


class SubmittedTrial(BaseModel):
    """The trial the participant submitted (never a newer, unsubmitted agent) and its bonus."""

    policy_id: int
    #: 1-based position in the participant's history; None if submitted by a policy with none.
    trial: int | None
    #: The nominal EAS of that trial.
    nominal_eas: float | None
    submitted_at: datetime
    #: Average speed from rest at unseen positions, and the bonus it earned (once evaluated).
    bonus_eas: float | None
    bonus: float | None
    base_payment: float | None
    evaluation_job_id: str | None
    evaluated_at: datetime | None


class ParticipantOverview(BaseModel):
    id: int
    label: str | None
    join_code: str
    condition: store.Condition
    #: Where the participant stands in the study protocol (the store's stage; a study without a
    #: protocol has `teaching` until the submission, then `done`).
    stage: p.Stage
    #: When they entered that stage.
    stage_entered_at: datetime | None
    withdrawn: bool
    withdrawn_at: datetime | None
    #: Whether the join code has been redeemed.
    joined: bool
    #: Has an instruction or a demonstration.
    taught: bool
    #: Has at least one train-and-test or test drive.
    trained: bool
    #: The practice gate (None in a study without a protocol).
    practice: PracticeProgress | None
    #: The surveys answered so far (`background`, `post_study`).
    surveys: list[p.SurveyForm]
    demonstrations_used: int
    demonstrations_total: int
    #: Steps in the used demonstrations, and in all of them.
    demonstration_steps_used: int
    demonstration_steps_total: int
    #: None for the baseline condition, which has no instructions.
    instructions_used: int | None
    instructions_total: int | None
    tests_done: int
    min_tests: int
    #: Trials (train-and-tests) so far, and the newest one's nominal EAS.
    trials: int
    last_nominal_eas: float | None
    last_activity_at: datetime | None
    current_job: CurrentJob | None
    submitted_policy_id: int | None
    submission: SubmittedTrial | None


class StudyOverview(BaseModel):
    study_id: int
    name: str
    min_tests: int
    has_protocol: bool
    generated_at: datetime
    participants: list[ParticipantOverview]


class QueuedJob(BaseModel):
    id: str
    kind: store.JobKind
    state: store.JobState
    participant_id: int | None
    parent_id: str | None
    stage: str | None
    progress: float
    attempts: int
    worker: str | None
    error: str | None
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    #: Seconds from queued to started (or to now, while queued).
    wait_seconds: float
    #: Seconds from started to finished (or to now, while running); None before it starts.
    run_seconds: float | None


def _seconds(start: datetime | None, end: datetime | None, now: datetime) -> float | None:
    if start is None:
        return None
    return max(0.0, ((end or now) - start).total_seconds())


# --- the overview ---------------------------------------------------------------------------

Rows = tuple[p.ProtocolStatus, list[store.Instruction], list[store.Demonstration],
             list[store.HistoryEntry], list[store.Job]]


async def _participant_rows(state: GatewayState, participant: store.Participant) -> Rows:
    pid = participant.id
    instructions = (state.store.list_instructions(pid) if participant.condition == "interpret"
                    else no_rows())
    return await asyncio.gather(state.store.protocol(pid), instructions,
                                state.store.list_demonstrations(pid), state.store.history(pid),
                                state.store.list_jobs(participant_id=pid, limit=20))


def current_job(jobs: list[store.Job]) -> CurrentJob | None:
    active = [job for job in jobs if job.state in ACTIVE_STATES]
    # The parent (a train-and-test chain) says more than the step it is running.
    chosen = next((job for job in active if job.parent_id is None), active[0] if active else None)
    if chosen is None:
        return None
    return CurrentJob(id=chosen.id, kind=chosen.kind, state=chosen.state, stage=chosen.stage,
                      progress=chosen.progress)


def submitted_trial(view: p.SubmissionView | None) -> SubmittedTrial | None:
    if view is None:
        return None
    return SubmittedTrial(policy_id=view.policy_id, trial=view.trial,
                          nominal_eas=view.nominal_eas, submitted_at=view.submitted_at,
                          bonus_eas=view.bonus_eas, bonus=view.bonus,
                          base_payment=view.base_payment,
                          evaluation_job_id=view.evaluation_job_id,
                          evaluated_at=view.evaluated_at)


def _practice(status: p.ProtocolStatus) -> PracticeProgress | None:
    gate = status.practice
    if gate is None:
        return None
    return PracticeProgress(required=gate.required, attempts=gate.attempts,
                            passes_in_row=gate.passes_in_row, passes_needed=gate.passes_needed,
                            max_attempts=gate.max_attempts, done=gate.done)


def _overview(participant: store.Participant, study: store.Study,
              rows: Rows) -> ParticipantOverview:
    status, instructions, demonstrations, history, jobs = rows
    # Discarded drives are kept for the record but are not part of the teaching.
    kept = [d for d in demonstrations if not d.discarded]
    used = [d for d in kept if d.used]
    times = [participant.joined_at, participant.submitted_at,
             *(visit.entered_at for visit in status.stages[1:]),  # the first is the enrolment
             *(i.updated_at for i in instructions), *(d.updated_at for d in demonstrations),
             *(h.created_at for h in history),
             *(j.finished_at or j.started_at or j.created_at for j in jobs)]
    interpret = participant.condition == "interpret"
    return ParticipantOverview(
        id=participant.id, label=participant.label, join_code=participant.join_code,
        condition=participant.condition, stage=status.stage,
        stage_entered_at=status.stages[-1].entered_at if status.stages else None,
        withdrawn=status.withdrawn_at is not None, withdrawn_at=status.withdrawn_at,
        joined=participant.joined_at is not None, taught=bool(instructions or demonstrations),
        trained=bool(history) or status.tested_count > 0, practice=_practice(status),
        surveys=status.surveys,
        demonstrations_used=len(used), demonstrations_total=len(kept),
        demonstration_steps_used=sum(d.length for d in used),
        demonstration_steps_total=sum(d.length for d in kept),
        instructions_used=sum(i.used for i in instructions) if interpret else None,
        instructions_total=len(instructions) if interpret else None,
        tests_done=status.tested_count, min_tests=study.min_tests, trials=len(history),
        last_nominal_eas=history[-1].nominal_eas if history else None,
        last_activity_at=max((t for t in times if t is not None), default=None),
        current_job=current_job(jobs), submitted_policy_id=participant.submitted_policy_id,
        submission=submitted_trial(status.submission))


@router.get("/studies/{study_id}/overview", response_model=StudyOverview)
async def study_overview(study_id: RecordId, request: Request, _: ExperimenterDep) -> StudyOverview:
    """Every participant's live state: protocol stage, counts, tests, the submitted trial and
    its bonus, the current job."""
    state = get_state(request)
    study, participants = await study_and_participants(state, study_id)
    rows = await gather_capped(partial(_participant_rows, state, one) for one in participants)
    return StudyOverview(study_id=study.id, name=study.name, min_tests=study.min_tests,
                         has_protocol=study.protocol is not None,
                         generated_at=datetime.now(UTC),
                         participants=[_overview(one, study, r)
                                       for one, r in zip(participants, rows, strict=True)])


# --- the job queue --------------------------------------------------------------------------


def _queued_job(job: store.Job, now: datetime) -> QueuedJob:
    return QueuedJob(
        id=job.id, kind=job.kind, state=job.state, participant_id=job.participant_id,
        parent_id=job.parent_id, stage=job.stage, progress=job.progress, attempts=job.attempts,
        worker=job.worker, error=job.error, created_at=job.created_at,
        started_at=job.started_at, finished_at=job.finished_at,
        wait_seconds=_seconds(job.queued_at, job.started_at, now) or 0.0,
        run_seconds=_seconds(job.started_at, job.finished_at, now))


@router.get("/jobs", response_model=list[QueuedJob])
async def job_queue(request: Request, _: ExperimenterDep,
                    state: store.JobState | None = None, kind: store.JobKind | None = None,
                    limit: int = Query(100, ge=1, le=1000)) -> list[QueuedJob]:
    """The job queue, newest first, optionally only one state or kind."""
    jobs = await get_state(request).store.list_jobs(state=state, kind=kind, limit=limit)
    now = datetime.now(UTC)
    return [_queued_job(job, now) for job in jobs]
