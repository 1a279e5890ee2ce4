"""A participant's instructions: add, list, move (used / not used, reorder), remove.

Removing only marks an instruction not used, as the study's interface did; deleting for good is
the experimenter's route. Only the InterPReT condition has instructions: every route here refuses
a baseline participant with a 403 that says so.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Request

from interpretrt.gateway.auth import require_participant
from interpretrt.gateway.conditions import require_interpret_condition
from interpretrt.gateway.errors import ERROR_RESPONSES, ApiError
from interpretrt.gateway.ownership import not_found
from interpretrt.gateway.path_params import RecordId
from interpretrt.gateway.schemas import InstructionCreate, ItemMove
from interpretrt.gateway.state import GatewayState, get_state
from interpretrt.input_rules import plain_text_problem
from interpretrt.store import schemas as store
from interpretrt.store.errors import NotFound

router = APIRouter(prefix="/instructions", tags=["instructions"], responses=ERROR_RESPONSES)


async def _instructing_participant(request: Request) -> store.Participant:
    participant = await require_participant(request)
    require_interpret_condition(participant, "instructions")
    return participant


InstructingParticipant = Annotated[store.Participant, Depends(_instructing_participant)]


def _clean_text(text: str, limit: int) -> str:
    problem = plain_text_problem(text, multiline=True)
    if problem is not None:  # NUL and the like; tabs and newlines fold into spaces below
        raise ApiError(422, "invalid_instruction", f"the instruction {problem}",
                       {"field": "text"})
    cleaned = " ".join(text.split())
    if not cleaned:
        raise ApiError(422, "invalid_instruction",
                       "the instruction is empty: type one short driving instruction",
                       {"field": "text"})
    if len(cleaned) > limit:
        raise ApiError(422, "invalid_instruction",
                       f"the instruction is {len(cleaned)} characters long; keep it under "
                       f"{limit} characters (one short sentence)",
                       {"field": "text", "limit": limit, "length": len(cleaned)})
    return cleaned


async def _own_instruction(state: GatewayState, participant: store.Participant,
                           instruction_id: int) -> list[store.Instruction]:
    """All of the participant's instructions, after checking `instruction_id` is among them."""
    instructions = await state.store.list_instructions(participant.id)
    if not any(item.id == instruction_id for item in instructions):
        raise not_found("instruction", instruction_id)
    return instructions


@router.get("", response_model=list[store.Instruction])
async def list_instructions(participant: InstructingParticipant, request: Request,
                            used: bool | None = None) -> list[store.Instruction]:
    return await get_state(request).store.list_instructions(participant.id, used=used)


@router.post("", response_model=store.Instruction, status_code=201)
async def add_instruction(body: InstructionCreate, participant: InstructingParticipant,
                          request: Request) -> store.Instruction:
    state = get_state(request)
    text = _clean_text(body.text, state.settings.max_instruction_chars)
    return await state.store.add_instruction(participant.id, text, used=body.used)


@router.patch("/{instruction_id}", response_model=store.Instruction)
async def move_instruction(instruction_id: RecordId, body: ItemMove,
                           participant: InstructingParticipant,
                           request: Request) -> store.Instruction:
    """Move between used and not used (`used`), and/or to another place (`position`)."""
    if body.used is None and body.position is None:
        raise ApiError(422, "invalid_request", "send 'used' (true/false), 'position' (0 = first) "
                       "or both")
    state = get_state(request)
    instructions = await _own_instruction(state, participant, instruction_id)
    if body.used is not None:
        await state.store.set_instruction_used(instruction_id, body.used)
    if body.position is not None:
        order = [item.id for item in sorted(instructions, key=lambda item: item.position)]
        order.remove(instruction_id)
        order.insert(min(body.position, len(order)), instruction_id)
        await state.store.reorder_instructions(participant.id, order)
    return _find(await state.store.list_instructions(participant.id), instruction_id)


@router.delete("/{instruction_id}", response_model=store.Instruction)
async def remove_instruction(instruction_id: RecordId, participant: InstructingParticipant,
                             request: Request) -> store.Instruction:
    """Mark the instruction not used (it stays in the 'not used' list)."""
    state = get_state(request)
    await _own_instruction(state, participant, instruction_id)
    try:
        return await state.store.set_instruction_used(instruction_id, False)
    except NotFound:
        raise not_found("instruction", instruction_id) from None


def _find(instructions: list[store.Instruction], instruction_id: int) -> store.Instruction:
    for item in instructions:
        if item.id == instruction_id:
            return item
    raise not_found("instruction", instruction_id)
