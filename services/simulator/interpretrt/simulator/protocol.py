"""The live-driving WebSocket protocol: message types, the version, and checking what clients send.

Every message is one JSON object with a `type`. The client paces the simulation: each `action`
message advances it by exactly one step, so a browser sends them at 25 Hz and a test as fast as
it likes. docs/simulator-api.md describes the protocol for client writers; this module holds the
names and the checks, and must not touch the environment.

Client -> server: `open`, `action`, `reset`, `stop`.
Server -> client: `ready`, `state`, `saved`, `error`, `stopped`.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import Any

from interpretrt.carracing.spaces import ACTION_HIGH, ACTION_LOW, ACTION_NAMES
from interpretrt.carracing.start import NOMINAL_START, StartConfig
from interpretrt.carracing.suite_conditions import check_track_seed
from interpretrt.input_rules import loads_json, short_repr

PROTOCOL_VERSION = 1
CLIENT_TYPES = ("open", "action", "reset", "stop")


class ProtocolError(ValueError):
    """A client message that cannot be obeyed; `code` and `field` go into the `error` reply."""

    def __init__(self, code: str, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.code = code
        self.field = field

    def to_message(self) -> dict[str, Any]:
        return error_message(self.code, str(self), self.field)


def error_message(code: str, message: str, field: str | None = None) -> dict[str, Any]:
    reply: dict[str, Any] = {"type": "error", "code": code, "message": message}
    if field is not None:
        reply["field"] = field
    return reply


@dataclass(frozen=True, slots=True)
class OpenRequest:
    track_seed: int
    start: StartConfig
    #: Send the policy observation (tiles, indicators) with every state: for scripted clients and
    #: feature displays; a browser drawing the scene does not need it.
    observations: bool = False


def parse_message(text: str | bytes) -> dict[str, Any]:
    """The JSON object of a client message, with a known `type`."""
    try:
        message = loads_json(text)
    except ValueError as error:  # not JSON, not UTF-8, or nested too deeply
        raise ProtocolError("bad_json", f"message is not usable JSON ({error}); send one JSON "
                            "object per message") from error
    if not isinstance(message, dict):
        raise ProtocolError("bad_message", "send a JSON object with a 'type' field")
    kind = message.get("type")
    if kind not in CLIENT_TYPES:
        raise ProtocolError(
            "unknown_type", f"unknown message type {kind!r}; send one of {list(CLIENT_TYPES)}",
            "type",
        )
    return message


def parse_open(message: dict[str, Any]) -> OpenRequest:
    """Check an `open` message: protocol version, track seed and start configuration."""
    version = message.get("protocol", PROTOCOL_VERSION)
    if version != PROTOCOL_VERSION:
        raise ProtocolError(
            "bad_protocol",
            f"this server speaks protocol {PROTOCOL_VERSION}, the client asked for {version!r}",
            "protocol",
        )
    if "track_seed" not in message:
        raise ProtocolError("bad_track_seed", "'open' needs a 'track_seed' (an integer)",
                            "track_seed")
    try:
        seed = check_track_seed(message["track_seed"])
    except ValueError as error:
        raise ProtocolError("bad_track_seed", str(error), "track_seed") from error
    observations = message.get("observations", False)
    if not isinstance(observations, bool):
        raise ProtocolError("bad_message", "'observations' must be true or false",
                            "observations")
    return OpenRequest(seed, parse_start(message.get("start")), observations)


def parse_start(raw: object) -> StartConfig:
    """A StartConfig from a message's `start` field (absent or null: the nominal start)."""
    if raw is None:
        return NOMINAL_START
    try:
        return StartConfig.from_dict(raw)  # type: ignore[arg-type]  # from_dict checks it
    except (ValueError, TypeError) as error:
        raise ProtocolError("bad_start", str(error), "start") from error


def parse_action(message: dict[str, Any]) -> tuple[float, float, float]:
    """The `action` field: three finite numbers, steer in [-1, 1], gas and brake in [0, 1].

    Unlike a policy's output, a client's action is refused rather than clipped: a value out of
    range is a bug in the client that it should hear about.
    """
    raw = message.get("action")
    if not isinstance(raw, list) or len(raw) != 3:
        raise ProtocolError(
            "bad_action",
            f"'action' must be a list of 3 numbers [steer, gas, brake], got {_short(raw)}",
            "action",
        )
    values = []
    for name, value, low, high in zip(ACTION_NAMES, raw, ACTION_LOW.tolist(), ACTION_HIGH.tolist(),
                                      strict=True):
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ProtocolError("bad_action", f"{name} must be a number, got {_short(value)}",
                                "action")
        number = float(value)
        if not math.isfinite(number) or not low <= number <= high:
            raise ProtocolError(
                "bad_action", f"{name} must be a finite number in [{low:g}, {high:g}], "
                f"got {_short(value)}", "action",
            )
        values.append(number)
    return values[0], values[1], values[2]


def _short(value: object) -> str:
    if not _jsonable(value):
        return short_repr(value)
    text = json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _jsonable(value: object) -> bool:
    try:
        json.dumps(value, allow_nan=True)
    except (TypeError, ValueError, RecursionError):
        return False
    return True
