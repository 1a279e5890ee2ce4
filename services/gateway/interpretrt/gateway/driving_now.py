"""One live drive at a time per participant: the second tab that starts driving is told so.

A participant may hold several drive sockets (`max_live_drives`): a page opens one briefly just
to read the track's geometry. What they may not do is *drive* on two at once — two tabs would
record two interleaved demonstrations of one person. So the claim is taken by the first `action`
or `reset` a socket forwards (the moment driving starts), not by the socket opening, and held
until that socket closes. Another socket of the same participant that starts driving meanwhile
gets an `error` `driving_elsewhere` and close code 4409; its simulator session recorded nothing.

Kept per gateway process, like the other per-participant limits (docs/api.md): with several
gateway replicas, two tabs routed to different replicas are not caught.
"""

from __future__ import annotations

from interpretrt.gateway.drive_messages import error_frame, read_frame

#: Close code of a drive refused because the participant is driving on another socket.
CLOSE_DRIVING_ELSEWHERE = 4409

DRIVING_ELSEWHERE = error_frame(
    "driving_elsewhere", "You are already driving in another tab or window; finish or stop that "
    "drive first.")

#: The client messages that drive the car (an `open` or a `stop` does not).
_DRIVING_TYPES = frozenset({"action", "reset"})


class DrivingNow:
    """Which socket (any hashable owner) each participant is driving on."""

    def __init__(self) -> None:
        self._owner: dict[int, object] = {}

    def refusal(self, participant_id: int, owner: object, frame: str) -> str | None:
        """None when `frame` may go on (claiming the drive if it starts one), else the
        `error` frame to answer before closing `owner` with CLOSE_DRIVING_ELSEWHERE."""
        holder = self._owner.get(participant_id)
        if holder is owner:
            return None
        message = read_frame(frame)
        if not isinstance(message, dict) or message.get("type") not in _DRIVING_TYPES:
            return None
        if holder is not None:
            return DRIVING_ELSEWHERE
        self._owner[participant_id] = owner
        return None

    def release(self, participant_id: int, owner: object) -> None:
        """Drop the participant's claim if `owner` holds it (a refused socket held none)."""
        if self._owner.get(participant_id) is owner:
            del self._owner[participant_id]

    def driving(self, participant_id: int) -> bool:
        return participant_id in self._owner
