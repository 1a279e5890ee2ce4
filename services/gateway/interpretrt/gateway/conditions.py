"""What each study condition may do: the baseline condition has no instructions and no strategy."""

from __future__ import annotations

from interpretrt.gateway.errors import ApiError
from interpretrt.store_api.schemas import Participant


def require_interpret_condition(participant: Participant, what: str) -> None:
    """Refuse `what` for a participant of the baseline condition, saying why."""
    if participant.condition != "interpret":
        raise ApiError(
            403, "not_in_condition",
            f"{what} belongs to the InterPReT condition; this participant is in the "
            f"'{participant.condition}' condition, which teaches with demonstrations only",
            {"condition": participant.condition},
        )
