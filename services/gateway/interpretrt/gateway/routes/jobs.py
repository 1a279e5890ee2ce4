"""Train-and-test and job progress: submit the chain, poll a job, or stream it as SSE.

The stream subscribes to the job's Redis channel before it reads the job's row, so no event is
lost between the two; every few quiet seconds it reads the row again, so an event Redis dropped
(publishing is best effort) only delays the stream. When Redis does not answer at all, the stream
reads the row every second and reports its changes instead. It ends with an `end` event carrying
the final row once the job succeeded or failed. The frames are `interpretrt.jobs.event_stream`'s
models, the same ones the workers publish and the clients parse.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import AsyncIterator
from typing import Annotated

import anyio
from fastapi import APIRouter, Header, Request
from fastapi.responses import StreamingResponse
from redis.asyncio.client import PubSub
from redis.exceptions import RedisError

from interpretrt.gateway.auth import ParticipantDep
from interpretrt.gateway.errors import ERROR_RESPONSES, ApiError, queue_unavailable
from interpretrt.gateway.job_views import TERMINAL_STATES, job_view, sse_comment
from interpretrt.gateway.ownership import not_found, owned_by
from interpretrt.gateway.path_params import is_job_id
from interpretrt.gateway.schemas import JobView, TrainAndTestRequest
from interpretrt.gateway.state import GatewayState, get_state
from interpretrt.jobs import event_stream as es
from interpretrt.jobs.events import job_channel
from interpretrt.store_api import schemas as store
from interpretrt.store_api.errors import NotFound

log = logging.getLogger(__name__)
router = APIRouter(tags=["training"], responses=ERROR_RESPONSES)

#: Seconds without an event after which the stream re-reads the job row (and sends a comment).
_QUIET_S = 3.0


async def _own_job(state: GatewayState, participant_id: int, job_id: str) -> store.Job:
    if not is_job_id(job_id):
        raise not_found("job", job_id)  # no job can have that id
    try:
        job = await state.store.get_job(job_id)
    except NotFound:
        raise not_found("job", job_id) from None
    return owned_by(job, participant_id, "job", job_id)


IdempotencyKey = Annotated[str | None, Header(
    alias="Idempotency-Key", min_length=8, max_length=32, pattern=r"^[A-Za-z0-9_-]+$",
    description="Send the same key again (after a timeout, say) to get the same job back "
                "instead of starting a second one.")]


@router.post("/train-and-test", response_model=JobView, status_code=202)
async def train_and_test(participant: ParticipantDep, request: Request,
                         body: TrainAndTestRequest | None = None,
                         idempotency_key: IdempotencyKey = None) -> JobView:
    """Queue the chain restructure (InterPReT, when the instructions changed) → train → test
    drive → history entry; follow it at `/jobs/{id}` or `/jobs/{id}/events`."""
    from interpretrt.jobs import dispatch

    state = get_state(request)
    # Keys are namespaced by participant, so one participant's key never finds another's job.
    job_id = None if idempotency_key is None else f"p{participant.id}-{idempotency_key}"
    demos = await state.store.list_demonstrations(participant.id, used=True)
    if not demos:
        raise ApiError(409, "no_demonstrations", "there is no demonstration marked used: give "
                       "or move one into 'used' before training")
    try:
        job = await anyio.to_thread.run_sync(
            lambda: dispatch.submit_train_and_test(state.jobs, participant.id, job_id=job_id,
                                                   track_seed=state.settings.track_seed))
    except dispatch.JobAlreadyActive as error:
        raise ApiError(409, "job_active", error.message, error.details) from None
    except dispatch.QueueUnavailable:
        raise queue_unavailable() from None
    return job_view(job)


@router.get("/train-and-test/steps", response_model=list[es.StepView])
async def train_and_test_steps(_: ParticipantDep) -> list[es.StepView]:
    """The chain's steps in order and the stages each reports (`stage` in a progress event),
    so a page can place each event on its step's bar without a copy of the table."""
    return es.chain_steps()


@router.get("/jobs/{job_id}", response_model=JobView)
async def get_job(job_id: str, participant: ParticipantDep, request: Request) -> JobView:
    return job_view(await _own_job(get_state(request), participant.id, job_id))


class EventStreamResponse(StreamingResponse):
    """A Server-Sent Events stream (so OpenAPI puts the frames' model under its media type)."""

    media_type = "text/event-stream"


@router.get("/jobs/{job_id}/events", response_class=EventStreamResponse,
            responses={200: {"model": es.JobFrame,
                             "description": "Server-Sent Events: `snapshot` (a JobView), then "
                                            "`progress` events (a ProgressEvent each), then "
                                            "`end` (the final JobView). Each frame's `data` is "
                                            "one line of JSON; its `event` names the model. "
                                            "The schema describes one frame as "
                                            "`{event, data}`."}},
            # a frame is an object (its event and its data), not the default "string" body
            openapi_extra={"responses": {"200": {"content": {"text/event-stream": {
                "schema": {"type": "object"}}}}}})
async def job_events(job_id: str, participant: ParticipantDep,
                     request: Request) -> EventStreamResponse:
    state = get_state(request)
    await _own_job(state, participant.id, job_id)
    return EventStreamResponse(_stream(state, job_id, request),
                               headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"})


async def _subscribe(state: GatewayState, job_id: str) -> PubSub | None:
    """The job's progress channel, or None when Redis does not answer (the stream then polls)."""
    pubsub = state.redis.pubsub()
    try:
        await pubsub.subscribe(job_channel(state.jobs_settings.key_prefix, job_id))
    except RedisError as error:
        log.warning("job %s: no progress channel (%s); streaming from the store", job_id, error)
        await _close(pubsub)
        return None
    return pubsub


async def _close(pubsub: PubSub) -> None:
    with contextlib.suppress(RedisError):
        await pubsub.aclose()


async def _next_event(pubsub: PubSub | None) -> tuple[es.ProgressEvent | None, PubSub | None]:
    """The next event within a second, and the channel to keep reading (None: poll instead)."""
    if pubsub is None:
        await asyncio.sleep(1.0)
        return None, None
    try:
        message = await pubsub.get_message(ignore_subscribe_messages=True, timeout=1.0)
    except RedisError as error:
        log.warning("progress channel lost (%s); streaming from the store", error)
        await _close(pubsub)
        return None, None
    if message is None or message.get("type") != "message":
        return None, pubsub
    try:
        return es.parse_progress(message["data"]), pubsub
    except es.MalformedEvent as error:  # not ours to stream; the row still tells the progress
        log.warning("job channel: %s", error)
        return None, pubsub


def _row_event(job: store.Job) -> es.ProgressEvent:
    return es.ProgressEvent(job_id=job.id, state=job.state, stage=job.stage,
                            fraction=job.progress, message=job.message, source="store")


async def _stream(state: GatewayState, job_id: str, request: Request) -> AsyncIterator[bytes]:
    pubsub = await _subscribe(state, job_id)
    try:
        job = await state.store.get_job(job_id)
        counter = 0
        yield es.sse_frame(es.SNAPSHOT, job_view(job), counter)
        deadline = time.monotonic() + state.settings.sse_max_seconds
        quiet_since = time.monotonic()
        seen = (job.state, job.stage, job.progress)
        while job.state not in TERMINAL_STATES and time.monotonic() < deadline:
            if await request.is_disconnected():
                return
            event, pubsub = await _next_event(pubsub)
            if event is not None:
                counter += 1
                yield es.sse_frame(es.PROGRESS, event, counter)
                quiet_since = time.monotonic()
                if event.state not in TERMINAL_STATES:
                    continue
            elif pubsub is not None:
                if time.monotonic() - quiet_since < _QUIET_S:
                    continue
                yield sse_comment("waiting")
                quiet_since = time.monotonic()
            job = await state.store.get_job(job_id)
            if pubsub is None and (job.state, job.stage, job.progress) != seen \
                    and job.state not in TERMINAL_STATES:
                # Without Redis the row is the only source: report what changed in it.
                seen = (job.state, job.stage, job.progress)
                counter += 1
                yield es.sse_frame(es.PROGRESS, _row_event(job), counter)
        counter += 1
        yield es.sse_frame(es.END, job_view(job), counter)
    finally:
        if pubsub is not None:
            with contextlib.suppress(RedisError):
                await pubsub.unsubscribe()
            await _close(pubsub)
