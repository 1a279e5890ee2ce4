"""Whom a live drive belongs to: the `owner` claim a gateway puts into the simulator's `open`.

This is the contract between the two services: the gateway signs the claim (`owner_claim`), the
simulator checks it (`signature_matches`, through `interpretrt.simulator.owners`). The gateway
authenticates the participant; the simulator, which has no accounts, only learns the
participant's id from the claim, and needs it to store the drive itself when the gateway goes
away mid-drive. A claim is signed with HMAC-SHA256 under the store's internal token (both
services hold it already), so a client that reaches the simulator directly cannot attribute
drives to someone else.

    {"participant_id": 7, "practice": false, "signature": "<64 hex digits>"}

`practice` marks a drive on a practice track: never a demonstration, so the simulator drops its
recording instead of storing it.
"""

from __future__ import annotations

import hashlib
import hmac
from typing import Any

# Bound into every signature, so a MAC made for anything else under the same token never passes.
_CONTEXT = b"interpret-drive-owner-v1"


def owner_signature(secret: str, participant_id: int, practice: bool) -> str:
    """The claim's signature: HMAC-SHA256 of the context, the id and the practice flag."""
    message = _CONTEXT + f":{participant_id}:{int(practice)}".encode()
    return hmac.new(secret.encode(), message, hashlib.sha256).hexdigest()


def owner_claim(secret: str, participant_id: int, practice: bool) -> dict[str, Any]:
    """The signed claim a gateway sends in `open` (the JSON object under `owner`)."""
    return {"participant_id": participant_id, "practice": practice,
            "signature": owner_signature(secret, participant_id, practice)}


def signature_matches(signature: object, secret: str, participant_id: int,
                      practice: bool) -> bool:
    """Whether `signature` is this claim's, compared in constant time."""
    return isinstance(signature, str) and hmac.compare_digest(
        signature, owner_signature(secret, participant_id, practice))
