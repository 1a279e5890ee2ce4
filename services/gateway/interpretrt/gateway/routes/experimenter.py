"""The experimenter's routes: studies, participants (with their join codes), true deletion.

Deleting is the experimenter's alone and every deletion lands in the store's audit log with the
reason given; a participant "removing" an instruction or demonstration only marks it not used.
"""

from __future__ import annotations

import anyio
from fastapi import APIRouter, Request, Response

from interpretrt.gateway.auth import ExperimenterDep
from interpretrt.gateway.errors import ERROR_RESPONSES, ApiError, queue_unavailable
from interpretrt.gateway.job_views import job_view
from interpretrt.gateway.pagination import PageQueryDep, paged
from interpretrt.gateway.path_params import RecordId, is_job_id
from interpretrt.gateway.schemas import (
    DeletionBody,
    EvaluationRequest,
    JobView,
    ParticipantCreate,
    StudyCreate,
)
from interpretrt.gateway.state import GatewayState, get_state
from interpretrt.input_rules import short_repr
from interpretrt.store_api import schemas as store
from interpretrt.store_api.errors import NotFound

router = APIRouter(tags=["experimenter"], responses=ERROR_RESPONSES)


def _missing(kind: str, record_id: int) -> ApiError:
    return ApiError(404, "not_found", f"there is no {kind} with id {record_id}",
                    {"kind": kind, "id": record_id})


@router.post("/studies", response_model=store.Study, status_code=201)
async def create_study(body: StudyCreate, request: Request, _: ExperimenterDep) -> store.Study:
    fields = body.model_dump(exclude_unset=True, exclude={"name"})
    return await get_state(request).store.create_study(body.name, **fields)


@router.get("/studies", response_model=list[store.Study])
async def list_studies(request: Request, response: Response, page: PageQueryDep,
                       _: ExperimenterDep) -> list[store.Study]:
    """The studies, oldest first, a page at a time (docs/api.md, "Pages")."""
    studies = await get_state(request).store.list_studies(limit=page.fetch, after=page.after)
    return paged(studies, page, request, response)


@router.get("/studies/{study_id}", response_model=store.Study)
async def get_study(study_id: RecordId, request: Request, _: ExperimenterDep) -> store.Study:
    try:
        return await get_state(request).store.get_study(study_id)
    except NotFound:
        raise _missing("study", study_id) from None


@router.post("/studies/{study_id}/participants", response_model=store.Participant,
             status_code=201)
async def create_participant(study_id: RecordId, body: ParticipantCreate, request: Request,
                             _: ExperimenterDep) -> store.Participant:
    """Enrol a participant; hand them the `join_code` of the answer."""
    try:
        return await get_state(request).store.create_participant(
            study_id, label=body.label, condition=body.condition)
    except NotFound:
        raise _missing("study", study_id) from None


@router.get("/studies/{study_id}/participants", response_model=list[store.Participant])
async def list_participants(study_id: RecordId, request: Request, response: Response,
                            page: PageQueryDep, _: ExperimenterDep) -> list[store.Participant]:
    """The study's participants in enrolment order, a page at a time."""
    try:
        participants = await get_state(request).store.list_participants(
            study_id, limit=page.fetch, after=page.after)
    except NotFound:
        raise _missing("study", study_id) from None
    return paged(participants, page, request, response)


@router.get("/participants/{participant_id}", response_model=store.Participant)
async def get_participant(participant_id: RecordId, request: Request,
                          _: ExperimenterDep) -> store.Participant:
    try:
        return await get_state(request).store.get_participant(participant_id)
    except NotFound:
        raise _missing("participant", participant_id) from None


@router.delete("/admin/instructions/{instruction_id}", response_model=store.AuditEntry)
async def delete_instruction(instruction_id: RecordId, body: DeletionBody, request: Request,
                             experimenter: ExperimenterDep) -> store.AuditEntry:
    """Delete an instruction for good; the audit entry keeps a snapshot and the reason."""
    try:
        return await get_state(request).store.delete_instruction(
            instruction_id, actor=experimenter.name, reason=body.reason)
    except NotFound:
        raise _missing("instruction", instruction_id) from None


@router.delete("/admin/demonstrations/{demonstration_id}", response_model=store.AuditEntry)
async def delete_demonstration(demonstration_id: RecordId, body: DeletionBody, request: Request,
                               experimenter: ExperimenterDep) -> store.AuditEntry:
    """Delete a demonstration for good; the audit entry keeps a snapshot and the reason."""
    try:
        return await get_state(request).store.delete_demonstration(
            demonstration_id, actor=experimenter.name, reason=body.reason)
    except NotFound:
        raise _missing("demonstration", demonstration_id) from None


@router.post("/admin/participants/{participant_id}/evaluations", response_model=JobView,
             status_code=202)
async def evaluate_participant(participant_id: RecordId, body: EvaluationRequest, request: Request,
                               _: ExperimenterDep) -> JobView:
    """Queue the evaluation suite on the participant's policy (as the study did after the
    submission); follow it at `/admin/jobs/{id}`."""
    from interpretrt.jobs import dispatch

    state = get_state(request)
    policy_id = await _policy_to_evaluate(state, participant_id, body.policy_id)
    try:
        job = await anyio.to_thread.run_sync(lambda: dispatch.submit_evaluation(
            state.jobs, participant_id, policy_id, profile=body.profile))
    except dispatch.QueueUnavailable:
        raise queue_unavailable() from None
    return job_view(job)


async def _policy_to_evaluate(state: GatewayState, participant_id: int,
                              policy_id: int | None) -> int:
    try:
        participant = await state.store.get_participant(participant_id)
        agent = await state.store.get_agent(participant_id)
    except NotFound:
        raise _missing("participant", participant_id) from None
    chosen = policy_id or participant.submitted_policy_id or agent.current_policy_id
    if chosen is None:
        raise ApiError(409, "no_policy", f"participant {participant_id} has no trained policy")
    try:
        policy = await state.store.get_policy(chosen)
    except NotFound:
        raise _missing("policy", chosen) from None
    if policy.participant_id != participant_id:
        raise ApiError(422, "invalid_request", f"policy {chosen} is not participant "
                       f"{participant_id}'s", {"field": "policy_id"})
    return policy.id


@router.get("/admin/jobs/{job_id}", response_model=JobView)
async def get_any_job(job_id: str, request: Request, _: ExperimenterDep) -> JobView:
    if not is_job_id(job_id):  # no job can have that id
        raise ApiError(404, "not_found", f"there is no job with id {short_repr(job_id)}")
    try:
        return job_view(await get_state(request).store.get_job(job_id))
    except NotFound:
        raise ApiError(404, "not_found", f"there is no job with id {job_id!r}") from None


@router.get("/admin/policies/{policy_id}/evaluations", response_model=list[store.Evaluation])
async def list_evaluations(policy_id: RecordId, request: Request, response: Response,
                           page: PageQueryDep, _: ExperimenterDep) -> list[store.Evaluation]:
    try:
        evaluations = await get_state(request).store.list_evaluations(
            policy_id, limit=page.fetch, after=page.after)
    except NotFound:
        raise _missing("policy", policy_id) from None
    return paged(evaluations, page, request, response)


@router.get("/admin/audit", response_model=list[store.AuditEntry])
async def audit_log(request: Request, response: Response, page: PageQueryDep,
                    _: ExperimenterDep) -> list[store.AuditEntry]:
    """The newest entries first, a page at a time (each next page older)."""
    entries = await get_state(request).store.audit_log(page.fetch, after=page.after)
    return paged(entries, page, request, response)
