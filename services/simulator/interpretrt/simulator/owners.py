"""Whom a live drive belongs to: the `owner` claim a gateway puts into `open`.

The gateway authenticates the participant; the simulator, which has no accounts, only learns the
participant's id from the claim, and needs it to store the drive itself when the gateway goes
away mid-drive. A claim is signed with HMAC-SHA256 under the store's internal token (both
services hold it already), so a client that reaches the simulator directly cannot attribute
drives to someone else: an unsigned or wrongly signed claim is refused with `bad_owner`.

    {"participant_id": 7, "practice": false, "signature": "<64 hex digits>"}

`practice` marks a drive on a practice track: never a demonstration, so the simulator drops its
recording instead of storing it.
"""

from __future__ import annotations

import hashlib
import hmac
from dataclasses import dataclass
from typing import Any

from interpretrt.simulator.protocol import ProtocolError

_CONTEXT = b"interpret-drive-owner-v1"


@dataclass(frozen=True, slots=True)
class DriveOwner:
    participant_id: int
    practice: bool = False


def _signature(secret: str, participant_id: int, practice: bool) -> str:
    message = _CONTEXT + f":{participant_id}:{int(practice)}".encode()
    return hmac.new(secret.encode(), message, hashlib.sha256).hexdigest()


def owner_claim(secret: str, participant_id: int, practice: bool) -> dict[str, Any]:
    """The signed claim a gateway sends in `open` (the JSON object under `owner`)."""
    return {"participant_id": participant_id, "practice": practice,
            "signature": _signature(secret, participant_id, practice)}


def parse_owner(raw: object, secret: str) -> DriveOwner | None:
    """The owner of an `open` message's `owner` field (absent or null: no owner)."""
    if raw is None:
        return None
    if not isinstance(raw, dict):
        raise ProtocolError("bad_owner", "'owner' must be an object with participant_id, "
                            "practice and signature", "owner")
    participant_id, practice = raw.get("participant_id"), raw.get("practice", False)
    if isinstance(participant_id, bool) or not isinstance(participant_id, int) \
            or participant_id < 1:
        raise ProtocolError("bad_owner", "'owner.participant_id' must be a positive integer",
                            "owner")
    if not isinstance(practice, bool):
        raise ProtocolError("bad_owner", "'owner.practice' must be true or false", "owner")
    signature = raw.get("signature")
    if not isinstance(signature, str) or not hmac.compare_digest(
            signature, _signature(secret, participant_id, practice)):
        raise ProtocolError("bad_owner", "the owner claim is not signed with this simulator's "
                            "store token: only a gateway of this installation attributes drives "
                            "(a client leaves 'owner' out), and the gateway and the simulator "
                            "must be given the same INTERPRET_STORE_TOKEN", "owner")
    return DriveOwner(participant_id, practice)
