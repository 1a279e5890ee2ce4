"""The participant's side of the study protocol: where they stand, consent, the two surveys, the
practice gate, the debrief, withdrawal and the client's own events.

The store owns the rules (`interpretrt.store.protocol`): these routes pass the participant's
answers on under their token, so a participant can only ever move themselves. Practice laps are
not sent by the client: the live-driving relay measures each practice drive itself
(`routes.drive`) and records it, so the gate cannot be passed by typing numbers.
"""

from __future__ import annotations

import secrets

from fastapi import APIRouter, Request
from pydantic import BaseModel

from interpretrt.gateway.auth import ParticipantDep
from interpretrt.gateway.errors import ERROR_RESPONSES
from interpretrt.gateway.state import get_state
from interpretrt.store_api import protocol_schemas as p

router = APIRouter(tags=["protocol"], responses=ERROR_RESPONSES)


class PracticeView(p.PracticeStatus):
    #: A random practice track to drive next (open the live drive with this `track_seed`).
    next_track_seed: int


@router.get("/protocol", response_model=p.ProtocolStatus)
async def protocol(participant: ParticipantDep, request: Request) -> p.ProtocolStatus:
    """Where you stand in the study: your stage, what it asks of you, and what you did so far.
    A page reload asks this to land on the right page."""
    return await get_state(request).store.protocol(participant.id)


@router.post("/consent", response_model=p.ProtocolStatus)
async def consent(body: p.ConsentAnswer, participant: ParticipantDep,
                  request: Request) -> p.ProtocolStatus:
    """Agree to the consent form (`agree: true`), or decline it and leave (`false`)."""
    return await get_state(request).store.consent(participant.id, body.agree)


@router.post("/surveys/{form}", response_model=p.SurveyResponse, status_code=201)
async def answer_survey(form: p.SurveyForm, body: p.SurveyAnswers, participant: ParticipantDep,
                        request: Request) -> p.SurveyResponse:
    """Answer the background survey (before practice) or the post-study questionnaire (after
    the submission); `answers` maps each question's id to its answer."""
    return await get_state(request).store.answer_survey(participant.id, form, body.answers)


@router.get("/practice", response_model=PracticeView)
async def practice(participant: ParticipantDep, request: Request) -> PracticeView:
    """The practice gate so far, and a random practice track to drive next."""
    state = get_state(request)
    status = await state.store.protocol(participant.id)
    settings = state.settings
    track = settings.track_seed
    while track == settings.track_seed:  # a practice track is never the study's track
        track = settings.practice_track_seed_min + secrets.randbelow(
            settings.practice_track_seed_max - settings.practice_track_seed_min + 1)
    gate = status.practice or p.PracticeStatus(
        required=False, attempts=0, passes_in_row=0, passes_needed=0, max_attempts=0,
        pass_progress=0.0, pass_speed=0.0, done=True, last=None)
    return PracticeView(**gate.model_dump(), next_track_seed=track)


@router.post("/finish", response_model=p.ProtocolStatus)
async def finish(participant: ParticipantDep, request: Request) -> p.ProtocolStatus:
    """Close the study after reading the debrief."""
    return await get_state(request).store.finish(participant.id)


@router.post("/withdraw", response_model=p.ProtocolStatus)
async def withdraw(body: p.Withdrawal, participant: ParticipantDep,
                   request: Request) -> p.ProtocolStatus:
    """Leave the study at any stage. Nothing is deleted; your data is marked as withdrawn."""
    state = get_state(request)
    status = await state.store.withdraw(participant.id, body.reason)
    state.tokens.forget_participant(participant.id)
    return status


class EventAck(BaseModel):
    id: int


@router.post("/events", response_model=EventAck, status_code=201)
async def add_event(body: p.EventCreate, participant: ParticipantDep,
                    request: Request) -> EventAck:
    """Log what the page saw you do (a drive paused because the tab was hidden, a replay
    watched); the server logs its own changes itself."""
    event = await get_state(request).store.add_event(participant.id, body.kind, body.detail)
    return EventAck(id=event.id)
