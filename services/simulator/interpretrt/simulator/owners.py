"""The simulator's side of a live drive's `owner` claim: `parse_owner` reads the claim a gateway
put into `open` and refuses (`bad_owner`) a malformed one or one not signed with this
installation's store token. The claim's format and signature are `interpretrt.drive_owner`,
which the gateway signs with."""

from __future__ import annotations

from dataclasses import dataclass

from interpretrt.drive_owner import signature_matches
from interpretrt.simulator.protocol import ProtocolError


@dataclass(frozen=True, slots=True)
class DriveOwner:
    participant_id: int
    practice: bool = False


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
    if not signature_matches(signature, secret, participant_id, practice):
        raise ProtocolError("bad_owner", "the owner claim is not signed with this simulator's "
                            "store token: only a gateway of this installation attributes drives "
                            "(a client leaves 'owner' out), and the gateway and the simulator "
                            "must be given the same INTERPRET_STORE_TOKEN", "owner")
    return DriveOwner(participant_id, practice)
