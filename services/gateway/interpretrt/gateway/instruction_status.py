"""Whether the agent could use each instruction, in words a participant can act on.

The restructurer lists the instructions it could not map to anything the car can do in the
structure's `unmapped` (never dropped silently); the pages mark those with the reason and a hint.
An instruction added after the last restructure has not been read yet: it is "waiting" until the
next train-and-test.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Literal

from pydantic import BaseModel, Field

Understood = Literal["used", "unusable", "waiting"]
UNUSABLE_REASON = ("I could not use this one: it does not say anything the car can do with its "
                   "steering or its speed.")
UNUSABLE_HINT = ("Try saying what the car should do with its steering or speed, for example "
                 "“slow down before the bends” or “stay in the middle of the road”.")
WAITING_REASON = "Not read yet: train and test the agent to see whether it can use this one."


class InstructionStatus(BaseModel):
    instruction_id: int
    text: str
    status: Understood = Field(description="used: part of the structure; unusable: the "
                               "restructurer could not map it; waiting: added since")
    reason: str = ""
    hint: str = ""


def same_text(a: str, b: str) -> bool:
    """Instructions are the same when they differ only in case and spaces."""
    return " ".join(a.casefold().split()) == " ".join(b.casefold().split())


def statuses(instructions: Sequence[tuple[int, str]],
             structure: Mapping[str, Any] | None) -> list[InstructionStatus]:
    """One status per (id, text), judged against the agent's current structure."""
    structure = structure or {}
    read = [str(text) for text in structure.get("instructions") or []]
    unmapped = [str(text) for text in structure.get("unmapped") or []]
    out = []
    for instruction_id, text in instructions:
        if any(same_text(text, other) for other in unmapped):
            out.append(InstructionStatus(instruction_id=instruction_id, text=text,
                                         status="unusable", reason=UNUSABLE_REASON,
                                         hint=UNUSABLE_HINT))
        elif any(same_text(text, other) for other in read):
            out.append(InstructionStatus(instruction_id=instruction_id, text=text, status="used"))
        else:
            out.append(InstructionStatus(instruction_id=instruction_id, text=text,
                                         status="waiting", reason=WAITING_REASON))
    return out
