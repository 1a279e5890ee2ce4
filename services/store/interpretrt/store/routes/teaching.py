"""What a participant teaches with: instructions and demonstrations.

Neither is ever destroyed by a participant: "not used for training" is the `used` flag. Deleting
is an experimenter's act (`DELETE` with the actor's name) and leaves an audit entry holding the
record's metadata, written in the same transaction as the deletion.
"""

from __future__ import annotations

import hashlib
from typing import Annotated

from fastapi import APIRouter, File, Form, Request, Response, UploadFile, status
from pydantic import Field, ValidationError, field_validator
from sqlalchemy import func, select
from sqlalchemy.orm import Session, undefer
from starlette.concurrency import run_in_threadpool

from interpretrt.demonstration import MAX_NPZ_BYTES
from interpretrt.store import audit
from interpretrt.store import protocol as rules
from interpretrt.store.deps import (
    DbDep,
    IdPath,
    PageDep,
    SettingsDep,
    get_or_404,
    rows_of_participant,
)
from interpretrt.store.models import DemonstrationRow, InstructionRow, ParticipantRow, utcnow
from interpretrt.store.payloads import check_png, check_size, read_demonstration, read_upload
from interpretrt.store.result_keys import insert_once
from interpretrt.store.views import audit_view, demonstration_view, instruction_view
from interpretrt.store_api import schemas as s
from interpretrt.store_api.errors import Conflict, InvalidInput, NotFound
from interpretrt.store_api.schema_base import Input

router = APIRouter()

PNG = "image/png"
NPZ = "application/octet-stream"


def _participant(session: Session, participant_id: int) -> ParticipantRow:
    return get_or_404(session, ParticipantRow, participant_id, "participant")


# --- instructions ---------------------------------------------------------------------------


def _ordered_instructions(session: Session, participant_id: int,
                          used: bool | None = None) -> list[InstructionRow]:
    query = select(InstructionRow).where(InstructionRow.participant_id == participant_id)
    if used is not None:
        query = query.where(InstructionRow.used == used)
    return list(session.scalars(query.order_by(InstructionRow.position, InstructionRow.id)))


@router.post("/participants/{participant_id}/instructions", status_code=status.HTTP_201_CREATED)
def add_instruction(participant_id: IdPath, body: s.InstructionCreate, db: DbDep) -> s.Instruction:
    with db.transaction() as session:
        participant = _participant(session, participant_id)
        rules.require_teaching(participant, "adding an instruction")
        if participant.condition != "interpret":
            raise Conflict(f"participant {participant_id} is in the baseline condition, which "
                           "teaches by demonstrations only", code="baseline_has_no_instructions")
        last = session.scalar(select(func.max(InstructionRow.position))
                              .where(InstructionRow.participant_id == participant_id))
        row = InstructionRow(participant_id=participant_id, text=body.text, used=body.used,
                             position=0 if last is None else last + 1)
        session.add(row)
        session.flush()
        rules.log_event(session, participant_id, "instruction_added", instruction_id=row.id,
                        used=row.used)
        return instruction_view(row)


@router.get("/participants/{participant_id}/instructions")
def list_instructions(participant_id: IdPath, db: DbDep,
                      used: bool | None = None) -> list[s.Instruction]:
    where = () if used is None else (InstructionRow.used == used,)
    with db.read() as session:
        rows = rows_of_participant(session, participant_id, InstructionRow, *where,
                                   order_by=(InstructionRow.position, InstructionRow.id))
        return [instruction_view(row) for row in rows]


@router.put("/participants/{participant_id}/instructions/order")
def reorder_instructions(participant_id: IdPath, body: s.InstructionOrder,
                         db: DbDep) -> list[s.Instruction]:
    with db.transaction() as session:
        rules.require_teaching(_participant(session, participant_id), "reordering instructions")
        rows = {row.id: row for row in _ordered_instructions(session, participant_id)}
        if sorted(body.ids) != sorted(rows):
            raise InvalidInput(f"send every instruction id of participant {participant_id} "
                               f"exactly once (have {sorted(rows)}, got {body.ids})",
                               code="invalid_order")
        now = utcnow()
        for position, instruction_id in enumerate(body.ids):
            rows[instruction_id].position = position
            rows[instruction_id].updated_at = now
        rules.log_event(session, participant_id, "instructions_reordered", ids=body.ids)
        session.flush()
        return [instruction_view(rows[i]) for i in body.ids]


@router.patch("/instructions/{instruction_id}")
def set_instruction_used(instruction_id: IdPath, body: s.UsedUpdate, db: DbDep) -> s.Instruction:
    with db.transaction() as session:
        row = get_or_404(session, InstructionRow, instruction_id, "instruction")
        rules.require_teaching(_participant(session, row.participant_id),
                               "moving an instruction")
        if row.used != body.used:
            row.used = body.used
            row.updated_at = utcnow()
            rules.log_event(session, row.participant_id, "instruction_moved",
                            instruction_id=row.id, used=row.used)
        session.flush()
        return instruction_view(row)


class InstructionText(Input):
    """A participant's new wording of an instruction (checked as a new instruction is)."""

    text: str = Field(max_length=10 * s.MAX_INSTRUCTION_CHARS)

    @field_validator("text")
    @classmethod
    def _check_text(cls, value: str) -> str:
        return s.InstructionCreate._check_text(value)


@router.patch("/instructions/{instruction_id}/text")
def edit_instruction_text(instruction_id: IdPath, body: InstructionText,
                          db: DbDep) -> s.Instruction:
    """New wording for an instruction; the event log keeps the old and the new text, so an edit
    never destroys what the participant wrote (the row keeps its id, place and `used` flag)."""
    with db.transaction() as session:
        row = get_or_404(session, InstructionRow, instruction_id, "instruction")
        rules.require_teaching(_participant(session, row.participant_id),
                               "editing an instruction")
        if row.text != body.text:
            rules.log_event(session, row.participant_id, "instruction_edited",
                            instruction_id=row.id, old_text=row.text, new_text=body.text)
            row.text = body.text
            row.updated_at = utcnow()
        session.flush()
        return instruction_view(row)


@router.delete("/instructions/{instruction_id}")
def delete_instruction(instruction_id: IdPath, body: s.DeletionRequest, db: DbDep) -> s.AuditEntry:
    with db.transaction() as session:
        row = get_or_404(session, InstructionRow, instruction_id, "instruction")
        snapshot = instruction_view(row).model_dump(mode="json")
        # the participant's own log says it went, and by whose hand (the audit entry holds it)
        rules.log_event(session, row.participant_id, "instruction_deleted",
                        instruction_id=row.id, text=row.text, actor=body.actor)
        session.delete(row)
        entry = audit.record(session, actor=body.actor, action="delete",
                             target_type="instruction", target_id=instruction_id,
                             reason=body.reason, snapshot=snapshot)
        return audit_view(entry)


# --- demonstrations -------------------------------------------------------------------------


@router.post("/participants/{participant_id}/demonstrations",
             status_code=status.HTTP_201_CREATED)
async def add_demonstration(participant_id: IdPath, db: DbDep, settings: SettingsDep,
                            response: Response,
                            demonstration: Annotated[UploadFile, File()],
                            thumbnail: Annotated[UploadFile | None, File()] = None,
                            used: Annotated[bool, Form()] = True,
                            interrupted: Annotated[bool, Form()] = False,
                            note: Annotated[str, Form(max_length=s.MAX_TEXT_CHARS)] = "",
                            drive_key: Annotated[str | None, Form()] = None
                            ) -> s.Demonstration:
    """Store a demonstration; with a `drive_key` that is already stored, that demonstration
    again (200), so the gateway and the simulator storing the same drive make one row."""
    npz = await read_upload(demonstration, MAX_NPZ_BYTES, "demonstration")
    png = None
    if thumbnail is not None:
        png = check_png(await read_upload(thumbnail, settings.max_blob_bytes, "thumbnail"))
    # Parsing and the database work are blocking: keep them off the event loop.
    try:
        flags = s.DemonstrationFlags(used=used, interrupted=interrupted, note=note,
                                     drive_key=drive_key or None)
    except ValidationError as error:
        first = error.errors()[0]
        field = str(first["loc"][0]) if first["loc"] else "note"
        raise InvalidInput(f"{field}: {first['msg']}", code=f"invalid_{field}") from None
    stored, created = await run_in_threadpool(_store_demonstration, db, participant_id, npz,
                                              png, flags)
    if not created:
        response.status_code = status.HTTP_200_OK
    return stored


def _store_demonstration(db: DbDep, participant_id: int, npz: bytes, png: bytes | None,
                         flags: s.DemonstrationFlags) -> tuple[s.Demonstration, bool]:
    demo = read_demonstration(npz)
    with db.transaction() as session:
        participant = _participant(session, participant_id)
        # A drive already stored is the answer even once teaching closed: its second road
        # (the simulator after a gateway crash, or the reverse) must not fail.
        found = _demonstration_of_drive(session, flags.drive_key)
        if found is None:
            rules.require_teaching(participant, "recording a demonstration")
        row = DemonstrationRow(
            participant_id=participant_id, track_seed=int(demo.track_seed),
            start=demo.start.to_dict(), length=len(demo), source=demo.source,
            metrics=demo.metrics, npz=npz, npz_bytes=len(npz),
            sha256=hashlib.sha256(npz).hexdigest(), thumbnail=png,
            has_thumbnail=png is not None, used=flags.used, interrupted=flags.interrupted,
            note=flags.note, drive_key=flags.drive_key)
        row, created = insert_once(session, row,
                                   lambda: _demonstration_of_drive(session, flags.drive_key))
        if row.participant_id != participant_id:
            raise Conflict(f"drive {flags.drive_key} is stored already, as demonstration "
                           f"{row.id} of another participant; a drive belongs to the "
                           "participant who drove it", code="drive_key_taken")
        session.flush()
        if created:
            rules.log_event(session, participant_id, "demonstration_stored",
                            demonstration_id=row.id, steps=row.length, used=row.used,
                            interrupted=row.interrupted)
        return demonstration_view(row), created


def _demonstration_of_drive(session: Session, drive_key: str | None) -> DemonstrationRow | None:
    if drive_key is None:
        return None
    return session.scalars(select(DemonstrationRow)
                           .where(DemonstrationRow.drive_key == drive_key)).first()


@router.get("/participants/{participant_id}/demonstrations")
def list_demonstrations(participant_id: IdPath, db: DbDep, page: PageDep,
                        used: bool | None = None,
                        discarded: bool | None = None) -> list[s.Demonstration]:
    where = (() if used is None else (DemonstrationRow.used == used,)) \
        + (() if discarded is None else (DemonstrationRow.discarded == discarded,))
    with db.read() as session:
        rows = rows_of_participant(session, participant_id, DemonstrationRow, *where,
                                   *page.where(DemonstrationRow.id),
                                   order_by=(DemonstrationRow.id,), limit=page.limit)
        return [demonstration_view(row) for row in rows]


@router.get("/demonstrations/{demonstration_id}")
def get_demonstration(demonstration_id: IdPath, db: DbDep) -> s.Demonstration:
    with db.read() as session:
        return demonstration_view(get_or_404(session, DemonstrationRow, demonstration_id,
                                             "demonstration"))


@router.get("/demonstrations/{demonstration_id}/npz", response_class=Response,
            responses={200: {"content": {NPZ: {}}}})
def demonstration_npz(demonstration_id: IdPath, db: DbDep) -> Response:
    with db.read() as session:
        data = session.scalar(select(DemonstrationRow.npz)
                              .where(DemonstrationRow.id == demonstration_id))
    if data is None:
        raise NotFound(f"no demonstration with id {demonstration_id}",
                       code="demonstration_not_found")
    return Response(content=bytes(data), media_type=NPZ)


@router.get("/demonstrations/{demonstration_id}/thumbnail", response_class=Response,
            responses={200: {"content": {PNG: {}}}})
def demonstration_thumbnail(demonstration_id: IdPath, db: DbDep) -> Response:
    with db.read() as session:
        row = get_or_404(session, DemonstrationRow, demonstration_id, "demonstration")
        data = session.scalar(select(DemonstrationRow.thumbnail)
                              .where(DemonstrationRow.id == row.id))
    if data is None:
        raise NotFound(f"demonstration {demonstration_id} has no thumbnail",
                       code="thumbnail_not_found")
    return Response(content=bytes(data), media_type=PNG)


@router.put("/demonstrations/{demonstration_id}/thumbnail")
async def set_demonstration_thumbnail(demonstration_id: IdPath, request: Request, db: DbDep,
                                      settings: SettingsDep) -> s.Demonstration:
    png = check_png(check_size(await request.body(), settings.max_blob_bytes, "thumbnail"))
    return await run_in_threadpool(_store_thumbnail, db, demonstration_id, png)


def _store_thumbnail(db: DbDep, demonstration_id: int, png: bytes) -> s.Demonstration:
    with db.transaction() as session:
        row = session.scalar(select(DemonstrationRow).options(undefer(DemonstrationRow.thumbnail))
                             .where(DemonstrationRow.id == demonstration_id))
        if row is None:
            raise NotFound(f"no demonstration with id {demonstration_id}",
                           code="demonstration_not_found")
        row.thumbnail = png
        row.has_thumbnail = True
        row.updated_at = utcnow()
        session.flush()
        return demonstration_view(row)


@router.patch("/demonstrations/{demonstration_id}")
def set_demonstration_used(demonstration_id: IdPath, body: s.UsedUpdate,
                           db: DbDep) -> s.Demonstration:
    with db.transaction() as session:
        row = get_or_404(session, DemonstrationRow, demonstration_id, "demonstration")
        rules.require_teaching(_participant(session, row.participant_id),
                               "moving a demonstration")
        if row.discarded:
            raise Conflict(f"demonstration {demonstration_id} was discarded; it cannot be "
                           "used for training", code="demonstration_discarded")
        if row.used != body.used:
            row.used = body.used
            row.updated_at = utcnow()
            rules.log_event(session, row.participant_id, "demonstration_moved",
                            demonstration_id=row.id, used=row.used)
        session.flush()
        return demonstration_view(row)


@router.post("/demonstrations/{demonstration_id}/discard")
def discard_demonstration(demonstration_id: IdPath, db: DbDep) -> s.Demonstration:
    """The participant's "discard" on stopping a drive: never used, never listed to them, kept
    for the record (only an experimenter deletes)."""
    with db.transaction() as session:
        row = get_or_404(session, DemonstrationRow, demonstration_id, "demonstration")
        rules.require_teaching(_participant(session, row.participant_id),
                               "discarding a demonstration")
        if not row.discarded:
            row.discarded, row.used, row.updated_at = True, False, utcnow()
            rules.log_event(session, row.participant_id, "demonstration_discarded",
                            demonstration_id=row.id)
        session.flush()
        return demonstration_view(row)


@router.delete("/demonstrations/{demonstration_id}")
def delete_demonstration(demonstration_id: IdPath, body: s.DeletionRequest,
                         db: DbDep) -> s.AuditEntry:
    with db.transaction() as session:
        row = get_or_404(session, DemonstrationRow, demonstration_id, "demonstration")
        snapshot = demonstration_view(row).model_dump(mode="json")
        session.delete(row)
        entry = audit.record(session, actor=body.actor, action="delete",
                             target_type="demonstration", target_id=demonstration_id,
                             reason=body.reason, snapshot=snapshot)
        return audit_view(entry)
