"""The one ownership rule: a participant sees only records whose `participant_id` is their own.

A record of another participant is answered exactly like a record that does not exist (404), so
ids leak nothing about other participants.
"""

from __future__ import annotations

from typing import Protocol, TypeVar

from interpretrt.gateway.errors import ApiError
from interpretrt.input_rules import short_repr


class Owned(Protocol):
    @property
    def participant_id(self) -> int | None: ...


T = TypeVar("T", bound=Owned)


def not_found(kind: str, record_id: object) -> ApiError:
    if isinstance(record_id, str) and len(record_id) > 64:
        record_id = short_repr(record_id)  # a 10 000-character id is not echoed whole
    return ApiError(404, "not_found", f"you have no {kind} with id {record_id}",
                    {"kind": kind, "id": record_id})


def owned_by(record: T, participant_id: int, kind: str, record_id: object) -> T:
    """`record` if it belongs to the participant, else the same 404 as a missing record."""
    if record.participant_id != participant_id:
        raise not_found(kind, record_id)
    return record
