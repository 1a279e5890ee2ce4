"""A participant's instructions: add, list, move (used / not used, reorder), edit, remove, and
whether the agent could use each.

`DELETE` marks an instruction not used, as the study's interface did; `DELETE ?permanently=true`
deletes it through the store's audited deletion (the audit entry keeps its text, the event log
says who), and an edit (`PATCH /{id}/text`) is logged with the old and the new wording: nothing a
participant wrote is ever destroyed without a trace. An exact duplicate (ignoring case and spaces)
of another instruction is refused (409 `duplicate_instruction`). Only the InterPReT condition has
instructions: every route here refuses a baseline participant with a 403 that says so.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Request

from interpretrt.gateway.auth import ParticipantDep
from interpretrt.gateway.conditions import require_interpret_condition
from interpretrt.gateway.errors import ERROR_RESPONSES, ApiError
from interpretrt.gateway.instruction_status import InstructionStatus, same_text, statuses
from interpretrt.gateway.ownership import not_found
from interpretrt.gateway.path_params import RecordId
from interpretrt.gateway.routes.policy import require_teaching
from interpretrt.gateway.schemas import InstructionCreate, InstructionEdit, ItemMove
from interpretrt.gateway.state import GatewayState, get_state
from interpretrt.input_rules import plain_text_problem
from interpretrt.store_api import schemas as store
from interpretrt.store_api.errors import NotFound

router = APIRouter(prefix="/instructions", tags=["instructions"], responses=ERROR_RESPONSES)


async def _instructing_participant(participant: ParticipantDep) -> store.Participant:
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


def _refuse_duplicate(text: str, instructions: list[store.Instruction],
                      editing: int | None = None) -> None:
    for item in instructions:
        if item.id != editing and same_text(item.text, text):
            where = "used" if item.used else "not used"
            raise ApiError(409, "duplicate_instruction",
                           f"you already have this instruction (“{item.text}”, in {where}): "
                           "change its wording or move the one you have",
                           {"field": "text", "instruction_id": item.id})


@router.get("", response_model=list[store.Instruction])
async def list_instructions(participant: InstructingParticipant, request: Request,
                            used: bool | None = None) -> list[store.Instruction]:
    return await get_state(request).store.list_instructions(participant.id, used=used)


@router.post("", response_model=store.Instruction, status_code=201)
async def add_instruction(body: InstructionCreate, participant: InstructingParticipant,
                          request: Request) -> store.Instruction:
    state = get_state(request)
    text = _clean_text(body.text, state.settings.max_instruction_chars)
    _refuse_duplicate(text, await state.store.list_instructions(participant.id))
    return await state.store.add_instruction(participant.id, text, used=body.used)


@router.get("/status", response_model=list[InstructionStatus])
async def instruction_statuses(participant: InstructingParticipant,
                               request: Request) -> list[InstructionStatus]:
    """Whether the agent's current structure could use each instruction (with the reason and a
    hint when it could not), in the instructions' order."""
    state = get_state(request)
    instructions = await state.store.list_instructions(participant.id)
    agent = await state.store.get_agent(participant.id)
    return statuses([(item.id, item.text) for item in instructions], agent.structure)


@router.patch("/{instruction_id}/text", response_model=store.Instruction)
async def edit_instruction(instruction_id: RecordId, body: InstructionEdit,
                           participant: InstructingParticipant,
                           request: Request) -> store.Instruction:
    """New wording for an instruction (the event log keeps the old and the new text)."""
    state = get_state(request)
    text = _clean_text(body.text, state.settings.max_instruction_chars)
    instructions = await _own_instruction(state, participant, instruction_id)
    _refuse_duplicate(text, instructions, editing=instruction_id)
    return await state.store.edit_instruction_text(instruction_id, text)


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
                             request: Request, permanently: bool = False) -> store.Instruction:
    """Mark the instruction not used (it stays in the 'not used' list); with
    `permanently=true`, delete it (the audit log keeps its text, the event log the deletion) and
    answer with what was deleted."""
    state = get_state(request)
    instructions = await _own_instruction(state, participant, instruction_id)
    if permanently:
        # the store's deletion is the experimenter's route and does not check the stage
        await require_teaching(state, participant.id, "deleting an instruction")
        await state.store.delete_instruction(instruction_id, actor=f"participant:{participant.id}",
                                             reason="deleted by the participant")
        return _find(instructions, instruction_id)
    try:
        return await state.store.set_instruction_used(instruction_id, False)
    except NotFound:
        raise not_found("instruction", instruction_id) from None


def _find(instructions: list[store.Instruction], instruction_id: int) -> store.Instruction:
    for item in instructions:
        if item.id == instruction_id:
            return item
    raise not_found("instruction", instruction_id)
