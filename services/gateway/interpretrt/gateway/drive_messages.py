"""What the gateway reads in the live-driving messages it relays, and the errors it answers itself.

The relay passes messages through unchanged, with these exceptions:
- a binary frame is not part of the protocol: the client gets an `error` back (it never reaches
  the simulator, which would otherwise see the connection end);
- an `open` without a `track_seed` gets the study's track; an `open` naming a track this
  participant may not drive on (neither the study's track nor a practice track) gets an `error`
  saying which tracks are allowed, and is not forwarded;
- an `open` gets the gateway's signed `owner` claim (`interpretrt.drive_owner`), replacing
  any the client sent, so the simulator can store the drive itself if the gateway dies;
- a frame the gateway cannot read (not JSON, nested too deeply) goes to the simulator as it is,
  and the simulator answers with its own `error`.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

from interpretrt.gateway.settings import GatewaySettings
from interpretrt.input_rules import loads_json, short_repr


def error_frame(code: str, message: str, field: str | None = None) -> str:
    """An `error` message of the live-driving protocol, as the simulator words its own."""
    reply: dict[str, Any] = {"type": "error", "code": code, "message": message}
    if field is not None:
        reply["field"] = field
    return json.dumps(reply)


BINARY_FRAME_ERROR = error_frame(
    "bad_message", "binary frames are not part of the live-driving protocol: send each message "
    "as a text frame holding one JSON object")


def read_frame(text: str) -> Any:
    """The JSON of a client frame, or None when it is not readable JSON or nests too deeply
    (the simulator will say why)."""
    try:
        return loads_json(text)
    except ValueError:
        return None


def read_reply(text: str) -> Any:
    """The JSON of a simulator reply (the simulator's own output: no depth walk), or None."""
    try:
        return json.loads(text)
    except (ValueError, RecursionError):
        return None


def allowed_tracks(settings: GatewaySettings) -> str:
    if not settings.practice_tracks:
        return f"the study's track ({settings.track_seed})"
    return (f"the study's track ({settings.track_seed}) or a practice track "
            f"({settings.practice_track_seed_min} to {settings.practice_track_seed_max})")


def rewrite_open(text: str, settings: GatewaySettings,
                 owner: Callable[[bool], dict[str, Any]] | None = None
                 ) -> tuple[str | None, str | None]:
    """(the frame to forward, None) or (None, the error to answer) for one client frame.
    `owner(practice)` is the signed claim an `open` carries to the simulator."""
    message = read_frame(text)
    if not isinstance(message, dict) or message.get("type") != "open":
        return text, None
    message.setdefault("track_seed", settings.track_seed)
    seed = message["track_seed"]
    if isinstance(seed, int) and not isinstance(seed, bool) \
            and (seed == settings.track_seed or settings.is_practice_track(seed)):
        if owner is None:
            message.pop("owner", None)
        else:
            message["owner"] = owner(seed != settings.track_seed)
        return json.dumps(message), None
    return None, error_frame(
        "bad_track_seed", f"this study drives on {allowed_tracks(settings)}, not on "
        f"{short_repr(seed)}: send one of those as 'track_seed', or leave it out for the "
        "study's track", "track_seed")


def is_reply_with_recording(message: Any) -> bool:
    return isinstance(message, dict) and message.get("type") in ("saved", "stopped")


def ready_track(message: Any) -> int | None:
    """The track a `ready` reply says the session drives on (None: not a `ready`)."""
    if isinstance(message, dict) and message.get("type") == "ready":
        seed = message.get("track_seed")
        return seed if isinstance(seed, int) else None
    return None
