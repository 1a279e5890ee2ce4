"""The live-driving WebSocket endpoint: moves protocol messages between a client and its session.

A message the session refuses gets an `error` reply and the session goes on; so does a binary
frame, and a message the service fails on. A connection that drops mid-drive still saves what it
recorded, so a browser tab closed by accident loses nothing; when the drive has an owner (the
gateway's signed claim in `open`) and its peer went away without a stop — the gateway died —
the simulator hands what it holds of the drive to the store itself (`delivery.Courier`).
"""

from __future__ import annotations

import asyncio
import logging
from typing import Any

from fastapi import WebSocket, WebSocketDisconnect

from interpretrt.simulator.delivery import Courier
from interpretrt.simulator.owners import parse_owner
from interpretrt.simulator.protocol import (
    ProtocolError,
    error_message,
    parse_action,
    parse_message,
    parse_open,
    parse_start,
)
from interpretrt.simulator.session import DrivingSession, SessionRegistry
from interpretrt.simulator.sinks import DemonstrationSink

log = logging.getLogger(__name__)

BINARY_FRAME = ProtocolError("bad_message", "binary frames are not part of the live-driving "
                             "protocol: send each message as a text frame holding one JSON "
                             "object")


async def drive(websocket: WebSocket, registry: SessionRegistry, sink: DemonstrationSink,
                courier: Courier | None = None) -> None:
    """Serve one connection until the client stops or goes away."""
    await websocket.accept()
    session = DrivingSession(registry.new(), sink, courier)
    try:
        while True:
            frame = await websocket.receive()
            if frame["type"] == "websocket.disconnect":
                raise WebSocketDisconnect(frame.get("code", 1000))
            text = frame.get("text")
            if text is None:  # a binary frame: refused, the session goes on
                replies, finished = [BINARY_FRAME.to_message()], False
            else:
                replies, finished = _handle(session, text)
            for reply in replies:
                await websocket.send_json(reply)
            if finished:
                await websocket.close()
                return
    except WebSocketDisconnect:
        saved = session.save_recording(interrupted=True)
        if saved is not None:
            log.info("session %s disconnected; kept demonstration %s (%d steps)",
                     session.record.session_id, saved["demonstration"], saved["steps"])
        session.close()
        if session.owner is not None and courier is not None:
            # Shielded: the server cancelling this handler must not cut a delivery in half
            # (a half-done one is safe too: the sweep finishes it under the same key).
            await asyncio.shield(asyncio.to_thread(courier.deliver,
                                                   list(session.record.demonstrations)))
    finally:
        session.close()


def _handle(session: DrivingSession, text: str) -> tuple[list[dict[str, Any]], bool]:
    """The replies to one message, and whether the session is over."""
    try:
        message = parse_message(text)
        kind = message["type"]
        if kind == "open":
            request = parse_open(message)
            owner = None if session.courier is None else \
                parse_owner(message.get("owner"), session.courier.secret)
            return [session.open(request, owner)], False
        if kind == "action":
            return [session.act(parse_action(message))], False
        if kind == "reset":
            start = parse_start(message["start"]) if message.get("start") is not None else None
            return session.reset(start, discard=bool(message.get("discard", False))), False
        return [session.stop(interrupted=message.get("interrupted") is True)], True
    except ProtocolError as error:
        return [error.to_message()], False
    except Exception:  # a bug of ours: say so, keep the session (and its recording) alive
        log.exception("session %s: a message failed", session.record.session_id)
        return [error_message("internal_error", "the simulator failed on this message; the "
                              "error is in its log. Send 'reset' or 'stop' if the drive "
                              "misbehaves")], False
