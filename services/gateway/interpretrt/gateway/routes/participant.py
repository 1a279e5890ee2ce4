"""Joining with a join code, and `GET /me`: who the token belongs to and where they stand."""

from __future__ import annotations

from fastapi import APIRouter, Request

from interpretrt.gateway.auth import ParticipantDep
from interpretrt.gateway.errors import ERROR_RESPONSES, ApiError
from interpretrt.gateway.schemas import JoinRequest, JoinResponse, Me
from interpretrt.gateway.state import get_state
from interpretrt.store_api.errors import InvalidInput, NotFound

router = APIRouter(tags=["participant"], responses=ERROR_RESPONSES)


@router.post("/join", response_model=JoinResponse)
async def join(body: JoinRequest, request: Request) -> JoinResponse:
    """Trade the join code the experimenter handed out for a participant token."""
    try:
        credentials = await get_state(request).store.join(body.join_code.strip())
    except (NotFound, InvalidInput):
        raise ApiError(404, "unknown_join_code", "no participant has this join code: check it "
                       "with the experimenter") from None
    participant = credentials.participant
    get_state(request).tokens.forget_participant(participant.id)  # the old token is void now
    return JoinResponse(token=credentials.token, participant_id=participant.id,
                        condition=participant.condition)


@router.get("/me", response_model=Me)
async def me(participant: ParticipantDep, request: Request) -> Me:
    # Counters are read fresh (the token check may come from the cache), in one store read.
    fresh = await get_state(request).store.participant_status(participant.id)
    return Me(participant_id=fresh.id, study_id=fresh.study_id, condition=fresh.condition,
              label=fresh.label, current_policy_id=fresh.current_policy_id,
              tested_count=fresh.tested_count, min_tests=fresh.min_tests,
              submitted_policy_id=fresh.submitted_policy_id, stage=fresh.stage)
