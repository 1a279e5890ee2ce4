"""One participant's whole record, for the experimenter's live view: instructions, strategy,
demonstrations (with their replays), history, event log, survey answers, practice, submission
and bonus, stage visits; and the replays' bytes themselves.

Experimenter key only, and read only. The participant's own routes answer the same questions
under their token; these answer them for any participant, including what the participant no
longer sees (discarded drives, instructions they removed).
"""

from __future__ import annotations

import asyncio
import logging
from datetime import datetime
from typing import Any

import anyio
from fastapi import APIRouter, Request, Response
from pydantic import BaseModel

from interpretrt.gateway.auth import ExperimenterDep
from interpretrt.gateway.errors import ERROR_RESPONSES, ApiError
from interpretrt.gateway.export_tables import questions_of
from interpretrt.gateway.path_params import RecordId
from interpretrt.gateway.routes.study_admin import CurrentJob, current_job
from interpretrt.gateway.state import GatewayState, get_state
from interpretrt.gateway.strategy_text import StrategyText, strategy_of
from interpretrt.gateway.study_reads import missing, no_rows
from interpretrt.store_api import protocol_schemas as p
from interpretrt.store_api import schemas as store
from interpretrt.store_api.errors import NotFound

log = logging.getLogger(__name__)
router = APIRouter(prefix="/admin", tags=["experimenter"], responses=ERROR_RESPONSES)

API_PREFIX = "/api/v1"
NPZ: dict[int | str, dict[str, Any]] = {200: {"content": {"application/octet-stream": {}}}}


# --- schemas --------------------------------------------------------------------------------


class PolicyStrategy(BaseModel):
    policy_id: int
    kind: store.PolicyKind
    #: The trial this policy is (1-based position in the history), if it has an entry.
    trial: int | None
    nominal_eas: float | None
    created_at: datetime
    #: The instructions and demonstrations it was trained on (the snapshot taken then).
    instructions: list[str]
    demonstration_ids: list[int]
    #: The strategy in plain words, with its learned constants, and warnings (sign flips).
    summary: str
    warnings: list[str]
    variables: str
    connections: str
    code: str


class Strategies(BaseModel):
    #: The newest trained policy, and the submitted one (the same when the newest was submitted).
    current: PolicyStrategy | None
    submitted: PolicyStrategy | None


class DemonstrationView(store.Demonstration):
    #: The recorded drive (`Demonstration.to_npz()`), to replay it.
    replay_url: str


class Trial(BaseModel):
    trial: int
    id: int
    policy_id: int
    nominal_eas: float | None
    rollout_id: int | None
    #: The test drive after the training, to replay it (an npz of x, y, angle, speed, actions).
    replay_url: str | None
    submitted: bool
    created_at: datetime


class SurveyAnswer(BaseModel):
    question_id: str
    #: The question as the study asked it ("" if the protocol no longer has it).
    question: str
    kind: str
    answer: int | float | str | None


class SurveyView(BaseModel):
    id: int
    form: p.SurveyForm
    created_at: datetime
    answers: list[SurveyAnswer]
    #: `sus_sum` (0-40) and `sus_score` (0-100) when the ten SUS items were answered.
    scores: dict[str, float]


class StageVisitView(BaseModel):
    stage: p.Stage
    entered_at: datetime
    #: When they moved on (None: still there).
    left_at: datetime | None
    seconds: float | None


class ParticipantDetail(BaseModel):
    participant: store.Participant
    study_id: int
    study_name: str
    has_protocol: bool
    stage: p.Stage
    withdrawn_at: datetime | None
    stages: list[StageVisitView]
    tested_count: int
    min_tests: int
    #: None for the baseline condition, which has no instructions.
    instructions: list[store.Instruction] | None
    strategy: Strategies
    demonstrations: list[DemonstrationView]
    history: list[Trial]
    events: list[p.Event]
    surveys: list[SurveyView]
    practice: p.PracticeStatus | None
    practice_attempts: list[p.PracticeAttempt]
    submission: p.SubmissionView | None
    current_job: CurrentJob | None


# --- reading it -----------------------------------------------------------------------------


async def _strategy_text(state: GatewayState, policy: store.Policy) -> StrategyText:
    cached = state.strategies.get(policy.id)
    if cached is not None:
        return cached
    weights = await state.store.policy_weights(policy.id)
    try:
        text = await anyio.to_thread.run_sync(strategy_of, weights)
    except ValueError as error:  # an artefact without a readable header: the stored summary
        log.warning("policy %s: no summary from its artefact (%s)", policy.id, error)
        text = StrategyText(policy.summary or policy.description, [])
    state.remember_strategy(policy.id, text)
    return text


async def _policy_strategy(state: GatewayState, policy_id: int | None,
                           trials: dict[int, int]) -> PolicyStrategy | None:
    if policy_id is None:
        return None
    policy = await state.store.get_policy(policy_id)
    text = await _strategy_text(state, policy)
    return PolicyStrategy(
        policy_id=policy.id, kind=policy.kind, trial=trials.get(policy.id),
        nominal_eas=policy.nominal_eas, created_at=policy.created_at,
        instructions=[str(item.get("text", "")) for item in policy.instructions],
        demonstration_ids=policy.demonstration_ids, summary=text.text, warnings=text.warnings,
        variables=policy.variables, connections=policy.connections, code=policy.code)


def _surveys(study: store.Study, responses: list[p.SurveyResponse]) -> list[SurveyView]:
    questions = questions_of(study)
    views = []
    for response in responses:
        answers = []
        for question_id, answer in response.answers.items():
            question = questions.get((response.form, question_id))
            answers.append(SurveyAnswer(question_id=question_id,
                                        question=question.text if question else "",
                                        kind=question.kind if question else "", answer=answer))
        views.append(SurveyView(id=response.id, form=response.form,
                                created_at=response.created_at, answers=answers,
                                scores=response.scores))
    return views


def _visits(stages: list[p.StageVisit]) -> list[StageVisitView]:
    views = []
    for visit, after in zip(stages, [*stages[1:], None], strict=True):
        left = after.entered_at if after else None
        views.append(StageVisitView(stage=visit.stage, entered_at=visit.entered_at, left_at=left,
                                    seconds=(left - visit.entered_at).total_seconds()
                                    if left else None))
    return views


@router.get("/participants/{participant_id}/detail", response_model=ParticipantDetail)
async def participant_detail(participant_id: RecordId, request: Request,
                             _: ExperimenterDep) -> ParticipantDetail:
    """Everything one participant did and answered, and where they stand."""
    state = get_state(request)
    try:
        participant = await state.store.get_participant(participant_id)
    except NotFound:
        raise missing("participant", participant_id) from None
    pid = participant.id
    interpret = participant.condition == "interpret"
    # Two gathers of five, run together: asyncio.gather's types stop at six awaitables.
    ((study, status, agent, instructions, demonstrations),
     (history, events, responses, attempts, jobs)) = await asyncio.gather(
        asyncio.gather(
            state.store.get_study(participant.study_id), state.store.protocol(pid),
            state.store.get_agent(pid),
            state.store.list_instructions(pid) if interpret else no_rows(),
            state.store.list_demonstrations(pid)),
        asyncio.gather(
            state.store.history(pid), state.store.list_events(pid),
            state.store.list_surveys(pid),
            # The store lists practice attempts per study only; a study has a few hundred.
            state.store.study_practice_attempts(participant.study_id),
            state.store.list_jobs(participant_id=pid, limit=20)))
    trials = {entry.policy_id: number for number, entry in enumerate(history, start=1)}
    submitted_id = status.submission.policy_id if status.submission else None
    current, submitted = await asyncio.gather(
        _policy_strategy(state, agent.current_policy_id, trials),
        _policy_strategy(state, submitted_id, trials))
    return ParticipantDetail(
        participant=participant, study_id=study.id, study_name=study.name,
        has_protocol=status.has_protocol, stage=status.stage, withdrawn_at=status.withdrawn_at,
        stages=_visits(status.stages), tested_count=status.tested_count,
        min_tests=status.min_tests, instructions=instructions if interpret else None,
        strategy=Strategies(current=current, submitted=submitted),
        demonstrations=[DemonstrationView(
            **d.model_dump(), replay_url=f"{API_PREFIX}/admin/demonstrations/{d.id}/npz")
            for d in demonstrations],
        history=[Trial(trial=number, id=h.id, policy_id=h.policy_id, nominal_eas=h.nominal_eas,
                       rollout_id=h.rollout_id,
                       replay_url=f"{API_PREFIX}/admin/rollouts/{h.rollout_id}/trajectory"
                       if h.rollout_id else None,
                       submitted=h.policy_id == submitted_id, created_at=h.created_at)
                 for number, h in enumerate(history, start=1)],
        events=events, surveys=_surveys(study, responses), practice=status.practice,
        practice_attempts=[a for a in attempts if a.participant_id == pid],
        submission=status.submission, current_job=current_job(jobs))


# --- the replays ----------------------------------------------------------------------------


@router.get("/demonstrations/{demonstration_id}/npz", response_class=Response, responses=NPZ)
async def demonstration_npz(demonstration_id: RecordId, request: Request,
                            _: ExperimenterDep) -> Response:
    """Any participant's recorded drive, as `Demonstration.to_npz()` bytes."""
    try:
        data = await get_state(request).store.demonstration_npz(demonstration_id)
    except NotFound:
        raise missing("demonstration", demonstration_id) from None
    return Response(data, media_type="application/octet-stream", headers={
        "Content-Disposition": f'attachment; filename="demonstration-{demonstration_id}.npz"'})


@router.get("/rollouts/{rollout_id}/trajectory", response_class=Response, responses=NPZ)
async def rollout_trajectory(rollout_id: RecordId, request: Request,
                             _: ExperimenterDep) -> Response:
    """Any agent's test drive, per step (npz: x, y, angle, speed, actions, readout_*)."""
    state = get_state(request)
    try:
        rollout = await state.store.get_rollout(rollout_id)
        if not rollout.has_trajectory:
            raise ApiError(404, "no_trajectory",
                           f"rollout {rollout_id} was stored without its trajectory")
        data = await state.store.rollout_trajectory(rollout_id)
    except NotFound:
        raise missing("rollout", rollout_id) from None
    return Response(data, media_type="application/octet-stream", headers={
        "Content-Disposition": f'attachment; filename="rollout-{rollout_id}.npz"'})
