"""The agent's policy: its strategy in English, test drives from a start, the performance history,
and the submission of the final policy.

A test drive (`POST /rollouts`, or `POST /rollouts/stream` to watch it while it is computed) runs
in the simulator with the policy's artefact and is recorded
in the store as a `test` rollout: the store counts those (and the drive after each train-and-test)
as the participant's tests, and refuses a submission before the study's minimum (four in the
paper's study) with the reason.
"""

from __future__ import annotations

import base64
import logging
from typing import Any

import anyio
import httpx
from fastapi import APIRouter, Request, Response
from fastapi.responses import StreamingResponse
from starlette.background import BackgroundTask

from interpretrt.gateway.auth import ParticipantDep
from interpretrt.gateway.conditions import require_interpret_condition
from interpretrt.gateway.errors import ERROR_RESPONSES, ApiError
from interpretrt.gateway.history_view import HistoryView, history_view
from interpretrt.gateway.instruction_status import statuses
from interpretrt.gateway.ownership import not_found, owned_by
from interpretrt.gateway.pagination import PageQueryDep, paged
from interpretrt.gateway.path_params import OptionalRecordId, RecordId
from interpretrt.gateway.recording_cache import recording, rollout_etag
from interpretrt.gateway.schemas import (
    RolloutRequest,
    RolloutView,
    Strategy,
    StrategyPoint,
    SubmitRequest,
    SubmitResponse,
)
from interpretrt.gateway.state import GatewayState, get_state
from interpretrt.gateway.strategy_text import StrategyText, strategy_of
from interpretrt.gateway.test_drive_stream import (
    MEDIA_TYPE,
    STREAM_DESCRIPTION,
    RelayedDrive,
    open_simulator_stream,
    simulator_message,
    simulator_refusal,
)
from interpretrt.gateway.trajectories import trajectory_npz
from interpretrt.store_api import schemas as store
from interpretrt.store_api.errors import NotFound
from interpretrt.store_api.protocol_schemas import ProtocolSettings, SubmissionView

log = logging.getLogger(__name__)
router = APIRouter(tags=["policy"], responses=ERROR_RESPONSES)


async def _policy(state: GatewayState, participant: store.Participant,
                  policy_id: int | None) -> store.Policy:
    """The participant's policy `policy_id`, or their current one when None."""
    if policy_id is None:
        agent = await state.store.get_agent(participant.id)
        if agent.current_policy_id is None:
            raise ApiError(409, "no_policy", "the agent has not been trained yet: run "
                           "train-and-test first (POST /api/v1/train-and-test)")
        policy_id = agent.current_policy_id
    try:
        policy = await state.store.get_policy(policy_id)
    except NotFound:
        raise not_found("policy", policy_id) from None
    return owned_by(policy, participant.id, "policy", policy_id)


@router.get("/strategy", response_model=Strategy)
async def strategy(participant: ParticipantDep, request: Request) -> Strategy:
    """The current policy's strategy in plain language, with its learned constants."""
    require_interpret_condition(participant, "the strategy summary")
    state = get_state(request)
    policy = await _policy(state, participant, None)
    texts = [str(item.get("text", "")) for item in policy.instructions]
    agent = await state.store.get_agent(participant.id)
    structure = agent.structure or {}
    strategy = state.strategies.get(policy.id)
    if strategy is None:
        weights = await state.store.policy_weights(policy.id)
        notes = [str(note) for note in structure.get("notes") or []]
        try:
            strategy = await anyio.to_thread.run_sync(strategy_of, weights, notes, texts)
        except ValueError as error:
            log.warning("policy %s: no summary from its artefact (%s)", policy.id, error)
            strategy = StrategyText(policy.summary or policy.description, [])
        state.remember_strategy(policy.id, strategy)
    plain = strategy.plain
    points = [StrategyPoint(text=p.text, technical=p.technical, instructions=p.instructions,
                            origin=p.origin, warnings=p.warnings,
                            part=p.part)
              for p in (plain.points if plain else [])]
    unusable = [item for item in statuses(
        [(int(item.get("id") or n), str(item.get("text", "")))
         for n, item in enumerate(policy.instructions, 1)], structure)
                if item.status == "unusable"]
    return Strategy(policy_id=policy.id, summary=strategy.text, instructions=texts,
                    warnings=strategy.warnings, points=points,
                    general_warnings=plain.warnings if plain else [],
                    unusable_instructions=unusable)


@router.get("/policies/{policy_id}", response_model=store.Policy)
async def get_policy(policy_id: RecordId, participant: ParticipantDep,
                     request: Request) -> store.Policy:
    return await _policy(get_state(request), participant, policy_id)


@router.post("/rollouts", response_model=RolloutView, status_code=201)
async def test_drive(body: RolloutRequest, participant: ParticipantDep,
                     request: Request) -> RolloutView:
    """Let the agent drive from the start configuration given; counts as one test. A
    participant runs at most `INTERPRET_GATEWAY_MAX_CONCURRENT_TEST_DRIVES` at once (429)."""
    state = get_state(request)
    await require_teaching(state, participant.id, "testing the agent")
    policy = await _policy(state, participant, body.policy_id)
    start = body.start.model_dump()
    async with state.test_drives.hold(participant.id):
        weights = await state.store.policy_weights(policy.id)
        trajectory = await _simulate(state, weights, start, body.max_steps)
    return await _record_test(state, participant.id, policy.id, start, trajectory)


@router.post("/rollouts/stream", response_class=StreamingResponse,
             responses={200: {"content": {MEDIA_TYPE: {}}, "description": STREAM_DESCRIPTION}})
async def test_drive_stream(body: RolloutRequest, participant: ParticipantDep,
                            request: Request) -> StreamingResponse:
    """`POST /rollouts`, streamed: the drive's states arrive as the simulator computes them, so
    the page can show the car moving and "step 340 of 1000" instead of waiting for the whole
    drive. The last line holds the stored rollout, the same as `POST /rollouts` answers."""
    state = get_state(request)
    await require_teaching(state, participant.id, "testing the agent")
    policy = await _policy(state, participant, body.policy_id)
    start = body.start.model_dump()
    state.test_drives.acquire(participant.id)  # a 429 now, not inside the stream
    try:
        weights = await state.store.policy_weights(policy.id)
        upstream = await open_simulator_stream(state.simulator, _rollout_body(
            state, weights, start, body.max_steps))
    except BaseException:
        state.test_drives.release(participant.id)
        raise

    async def record(trajectory: dict[str, Any]) -> dict[str, Any]:
        view = await _record_test(state, participant.id, policy.id, start, trajectory)
        return view.model_dump(mode="json")

    drive = RelayedDrive(upstream, record, lambda: state.test_drives.release(participant.id))
    return StreamingResponse(drive.lines(), media_type=MEDIA_TYPE,
                             headers={"Cache-Control": "no-store", "X-Accel-Buffering": "no"},
                             background=BackgroundTask(drive.close))


async def _record_test(state: GatewayState, participant_id: int, policy_id: int,
                       start: dict[str, Any], trajectory: dict[str, Any]) -> RolloutView:
    """Store a finished test drive as the participant's `test` rollout; its view."""
    metrics = dict(trajectory.get("metrics") or {})
    eas = metrics.get("eas")
    record = await state.store.create_rollout(policy_id, {
        "purpose": "test", "track_seed": state.settings.track_seed, "start": start,
        "metrics": metrics, "eas": eas if isinstance(eas, int | float) else None},
        trajectory=trajectory_npz(trajectory))
    refreshed = await state.store.get_participant(participant_id)
    return RolloutView(id=record.id, policy_id=policy_id, track_seed=record.track_seed,
                       start=record.start, eas=record.eas, metrics=record.metrics,
                       tested_count=refreshed.tested_count, trajectory=trajectory)


@router.get("/rollouts", response_model=list[store.Rollout])
async def list_rollouts(participant: ParticipantDep, request: Request, response: Response,
                        page: PageQueryDep,
                        policy_id: OptionalRecordId = None) -> list[store.Rollout]:
    """The drives of one of your policies (default: the current one), oldest first, a page at
    a time."""
    state = get_state(request)
    policy = await _policy(state, participant, policy_id)
    rollouts = await state.store.list_rollouts(policy.id, limit=page.fetch, after=page.after)
    return paged(rollouts, page, request, response)


@router.get("/rollouts/{rollout_id}/trajectory", response_class=Response,
            responses={200: {"content": {"application/octet-stream": {}},
                             "description": "npz: x, y, angle, speed, actions, readout_*"}})
async def rollout_trajectory(rollout_id: RecordId, participant: ParticipantDep,
                             request: Request) -> Response:
    """The per-step record of a drive, for a replay; with an ETag (`If-None-Match` gets a 304,
    `recording_cache`)."""
    state = get_state(request)
    try:
        rollout = await state.store.get_rollout(rollout_id)
    except NotFound:
        raise not_found("rollout", rollout_id) from None
    owned_by(rollout, participant.id, "rollout", rollout_id)
    if not rollout.has_trajectory:
        raise ApiError(404, "no_trajectory", f"rollout {rollout_id} was stored without its "
                       "trajectory")
    return await recording(request, rollout_etag(rollout.id, rollout.created_at),
                           lambda: state.store.rollout_trajectory(rollout_id))


def _rollout_body(state: GatewayState, weights: bytes, start: dict[str, Any],
                  max_steps: int) -> dict[str, Any]:
    return {"policy": {"artifact": base64.b64encode(weights).decode()},
            "track_seed": state.settings.track_seed, "start": start, "max_steps": max_steps}


async def _simulate(state: GatewayState, weights: bytes, start: dict[str, Any],
                    max_steps: int) -> dict[str, Any]:
    body = _rollout_body(state, weights, start, max_steps)
    try:
        response = await state.simulator.post("/v1/rollouts", json=body)
    except httpx.TransportError as error:
        raise ApiError(503, "unavailable", f"the simulator does not answer: {error}") from error
    if response.status_code >= 400:
        raise simulator_refusal(response.status_code, simulator_message(response))
    return response.json()


@router.get("/history", response_model=list[HistoryView])
async def history(participant: ParticipantDep, request: Request) -> list[HistoryView]:
    """One entry per train-and-test: the policy, its score on the nominal test drive, what
    practising in the simulator changed (InterPReT+; empty otherwise) and what the trainer's
    check found the training broke (empty when it passed)."""
    state = get_state(request)
    entries = await state.store.history(participant.id)
    return await history_view(entries, participant.condition, state.trial_notes,
                              state.store.policy_weights)


@router.post("/submit", response_model=SubmitResponse)
async def submit(participant: ParticipantDep, request: Request,
                 body: SubmitRequest | None = None) -> SubmitResponse:
    """Submit one trial as your final agent (default: the newest). This is final: teaching
    ends, and in a study with a protocol the agent's evaluation (and your bonus) starts."""
    state = get_state(request)
    body = body or SubmitRequest()
    updated = await state.store.submit(participant.id, body.policy_id,
                                       history_entry_id=body.history_entry_id)
    submission = await state.store.get_submission(participant.id)
    protocol = await state.store.protocol(participant.id)
    if protocol.settings is not None and submission.evaluation_job_id is None:
        submission = await _start_evaluation(state, participant.id, submission.policy_id,
                                             protocol.settings)
    return SubmitResponse(participant_id=updated.id, policy_id=submission.policy_id,
                          tested_count=updated.tested_count, submitted_at=updated.submitted_at,
                          trial=submission.trial, nominal_eas=submission.nominal_eas,
                          label=trial_label(submission.trial, submission.nominal_eas),
                          evaluation_job_id=submission.evaluation_job_id, stage=protocol.stage)


async def require_teaching(state: GatewayState, participant_id: int, action: str) -> None:
    """Refuse before the simulator runs (the store refuses the write anyway, but the person
    should not wait for a drive that cannot be kept)."""
    fresh = await state.store.get_participant(participant_id)
    if fresh.stage != "teaching":
        closed = fresh.stage in ("questionnaire", "debrief", "done")
        raise ApiError(409, "teaching_closed" if closed else "wrong_stage",
                       f"{action} is possible only while teaching the agent (you are at the "
                       f"{fresh.stage} stage)", {"stage": fresh.stage, "allowed": ["teaching"]})


def trial_label(trial: int | None, nominal_eas: float | None) -> str:
    """How the submit dialog names a trial: "Trial 3, average speed 47.2"."""
    name = f"Trial {trial}" if trial is not None else "Your latest agent"
    return name if nominal_eas is None else f"{name}, average speed {nominal_eas:.1f}"


async def _start_evaluation(state: GatewayState, participant_id: int, policy_id: int,
                            settings: ProtocolSettings) -> SubmissionView:
    """Queue the submitted agent's evaluation: the bonus starts, then the robustness suite.
    The job id is derived from the participant, so a repeated submit never queues two."""
    from interpretrt.jobs import dispatch

    job = await anyio.to_thread.run_sync(lambda: dispatch.submit_evaluation(
        state.jobs, participant_id, policy_id, profile=settings.evaluation_profile,
        job_id=f"submission-{participant_id}", bonus_starts=settings.bonus.starts,
        require=False))
    return await state.store.set_submission_evaluation_job(participant_id, job.id)


@router.get("/submission", response_model=SubmissionView)
async def submission(participant: ParticipantDep, request: Request) -> SubmissionView:
    """Your submitted trial, its evaluation and your bonus (once evaluated)."""
    return await get_state(request).store.get_submission(participant.id)
