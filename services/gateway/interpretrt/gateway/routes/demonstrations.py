"""A participant's demonstrations: upload (npz), list, read, move (used / not used), remove.

An upload is read whole (the body-size middleware caps it), checked by
`Demonstration.from_npz` — shapes, dtypes, finite values, action ranges, metadata — and against
the participant's quota (`limits`), and only then sent to the store, so a refused upload leaves
nothing behind. Live driving, which records demonstrations too, is `routes.drive`.
"""

from __future__ import annotations

from fastapi import APIRouter, Request, Response

from interpretrt.demonstration import Demonstration, DemonstrationError
from interpretrt.drive_notes import drive_note
from interpretrt.gateway.auth import ParticipantDep
from interpretrt.gateway.errors import ERROR_RESPONSES, ApiError
from interpretrt.gateway.limits import check_demonstration_quota
from interpretrt.gateway.ownership import not_found, owned_by
from interpretrt.gateway.pagination import PageQueryDep, paged
from interpretrt.gateway.path_params import RecordId
from interpretrt.gateway.recording_cache import demonstration_etag, recording
from interpretrt.gateway.schemas import ItemMove
from interpretrt.gateway.state import GatewayState, get_state
from interpretrt.store_api import schemas as store
from interpretrt.store_api.errors import NotFound

router = APIRouter(prefix="/demonstrations", tags=["demonstrations"], responses=ERROR_RESPONSES)

_NPZ_BODY = {
    "requestBody": {
        "required": True,
        "description": "The bytes of `Demonstration.to_npz()`: an npz archive with float32 "
                       "`tiles` (T, 8, 7), `indicators` (T, 7), `actions` (T, 3) and a JSON "
                       "`metadata` string (track_seed, start, source, metrics).",
        "content": {"application/octet-stream": {"schema": {"type": "string",
                                                            "format": "binary"}}},
    }
}


def check_npz(data: bytes) -> Demonstration:
    """The demonstration in `data`, or a 422 that says what was wrong with it."""
    if not data:
        raise ApiError(422, "invalid_demonstration",
                       "the body is empty: send the npz bytes of a demonstration")
    try:
        return Demonstration.from_npz(data)
    except DemonstrationError as error:
        raise ApiError(422, "invalid_demonstration", str(error)) from None


async def save_demonstration(state: GatewayState, participant_id: int, data: bytes,
                             used: bool = True, *, interrupted: bool = False,
                             min_steps: int | None = None,
                             drive_key: str | None = None) -> store.Demonstration:
    """Check, then store, one demonstration for the participant (the upload and the drive):
    its content, then the participant's quota, one upload of theirs at a time. With
    `min_steps` (a study protocol's drive rule), a drive that was cut off, is shorter than that
    or has no input at all is stored as not used, with a note that says why (the participant
    may still move it to used). A live drive's `drive_key` (the simulator's recording id) makes
    the write idempotent: the simulator may have stored the same drive already."""
    demonstration = check_npz(data)
    settings = state.settings
    note = "" if min_steps is None else drive_note(demonstration, interrupted=interrupted,
                                                   min_steps=min_steps)
    async with state.upload_locks.of(participant_id):
        existing = await state.store.list_demonstrations(participant_id)
        check_demonstration_quota(existing, len(data), settings.max_demonstrations,
                                  settings.max_demonstration_bytes)
        return await state.store.add_demonstration(participant_id, data, used=used and not note,
                                                   interrupted=interrupted, note=note,
                                                   drive_key=drive_key)


async def _own(state: GatewayState, participant_id: int,
               demonstration_id: int) -> store.Demonstration:
    try:
        record = await state.store.get_demonstration(demonstration_id)
    except NotFound:
        raise not_found("demonstration", demonstration_id) from None
    return owned_by(record, participant_id, "demonstration", demonstration_id)


@router.get("", response_model=list[store.Demonstration])
async def list_demonstrations(participant: ParticipantDep, request: Request, response: Response,
                              page: PageQueryDep,
                              used: bool | None = None) -> list[store.Demonstration]:
    """Your demonstrations, oldest first, a page at a time (docs/api.md, "Pages")."""
    demonstrations = await get_state(request).store.list_demonstrations(
        participant.id, used=used, discarded=False, limit=page.fetch, after=page.after)
    return paged(demonstrations, page, request, response)


@router.post("", response_model=store.Demonstration, status_code=201, openapi_extra=_NPZ_BODY)
async def upload_demonstration(participant: ParticipantDep, request: Request,
                               used: bool = True) -> store.Demonstration:
    """Upload a demonstration as npz bytes (`Content-Type: application/octet-stream`)."""
    data = await request.body()
    return await save_demonstration(get_state(request), participant.id, data, used=used)


@router.get("/{demonstration_id}", response_model=store.Demonstration)
async def get_demonstration(demonstration_id: RecordId, participant: ParticipantDep,
                            request: Request) -> store.Demonstration:
    return await _own(get_state(request), participant.id, demonstration_id)


@router.get("/{demonstration_id}/npz", response_class=Response,
            responses={200: {"content": {"application/octet-stream": {}}}})
async def get_demonstration_npz(demonstration_id: RecordId, participant: ParticipantDep,
                                request: Request, v: str | None = None) -> Response:
    """The recorded drive. With `v` = its `sha256` the answer may be cached for good
    (`recording_cache`); every answer has an ETag, and `If-None-Match` gets a 304."""
    state = get_state(request)
    record = await _own(state, participant.id, demonstration_id)
    return await recording(request, demonstration_etag(record.sha256),
                           lambda: state.store.demonstration_npz(demonstration_id),
                           immutable=v == record.sha256)


@router.patch("/{demonstration_id}", response_model=store.Demonstration)
async def move_demonstration(demonstration_id: RecordId, body: ItemMove,
                             participant: ParticipantDep,
                             request: Request) -> store.Demonstration:
    """Move between used and not used for training."""
    if body.position is not None:
        raise ApiError(422, "invalid_request", "demonstrations keep the order they were given "
                       "in: send only 'used' (true/false)", {"field": "position"})
    if body.used is None:
        raise ApiError(422, "invalid_request", "send 'used': true or false")
    state = get_state(request)
    await _own(state, participant.id, demonstration_id)
    return await state.store.set_demonstration_used(demonstration_id, body.used)


@router.post("/{demonstration_id}/discard", response_model=store.Demonstration)
async def discard_demonstration(demonstration_id: RecordId, participant: ParticipantDep,
                                request: Request) -> store.Demonstration:
    """Discard a drive (the "discard" choice after Stop): it is never used for training and no
    longer listed to you; the study keeps it on record."""
    state = get_state(request)
    await _own(state, participant.id, demonstration_id)
    return await state.store.discard_demonstration(demonstration_id)


@router.delete("/{demonstration_id}", response_model=store.Demonstration)
async def remove_demonstration(demonstration_id: RecordId, participant: ParticipantDep,
                               request: Request) -> store.Demonstration:
    """Mark the demonstration not used (it stays in the 'not used' list)."""
    state = get_state(request)
    await _own(state, participant.id, demonstration_id)
    return await state.store.set_demonstration_used(demonstration_id, False)
