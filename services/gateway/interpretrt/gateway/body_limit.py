"""An ASGI middleware that caps the size of every request body, streamed or not.

A `Content-Length` over the cap is refused before a byte is read. A body without one (chunked
transfer encoding) is counted as it streams in: the moment the count passes the cap the
application's `receive` raises, whatever the application was about to answer is dropped, and the
client gets a 413 in the API's error shape. Nothing of such a body reaches a route, so nothing of
it can be stored.
"""

from __future__ import annotations

import contextlib
import json
from typing import Any

from starlette.types import ASGIApp, Message, Receive, Scope, Send


class BodyTooLarge(Exception):
    """Raised inside `receive` when the streamed body passes the cap."""


def _too_large_message(limit: int) -> bytes:
    error = {"code": "payload_too_large",
             "message": f"the request body is larger than the gateway's limit of {limit} bytes: "
                        "send a smaller body (a demonstration of at most 1000 steps)",
             "details": {"limit_bytes": limit}}
    return json.dumps({"error": error}).encode()


async def _send_413(send: Send, limit: int) -> None:
    body = _too_large_message(limit)
    await send({"type": "http.response.start", "status": 413,
                "headers": [(b"content-type", b"application/json"),
                            (b"content-length", str(len(body)).encode()),
                            (b"connection", b"close")]})
    await send({"type": "http.response.body", "body": body})


def _declared_length(scope: Scope) -> int | None:
    for name, value in scope.get("headers", ()):
        if name == b"content-length":
            try:
                return int(value)
            except ValueError:
                return None
    return None


class BodyLimitMiddleware:
    """Refuse any HTTP request whose body is longer than `max_bytes`, counting the stream."""

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = _declared_length(scope)
        if declared is not None and declared > self.max_bytes:
            await _send_413(send, self.max_bytes)
            return
        state: dict[str, Any] = {"received": 0, "exceeded": False, "started": False}

        async def counting_receive() -> Message:
            message = await receive()
            if message["type"] == "http.request":
                state["received"] += len(message.get("body", b""))
                if state["received"] > self.max_bytes:
                    state["exceeded"] = True
                    raise BodyTooLarge
            return message

        async def guarded_send(message: Message) -> None:
            if state["exceeded"]:
                return  # the app's reaction to the cut-off body is replaced by our 413
            if message["type"] == "http.response.start":
                state["started"] = True
            await send(message)

        with contextlib.suppress(BodyTooLarge):
            await self.app(scope, counting_receive, guarded_send)
        if state["exceeded"] and not state["started"]:
            await _send_413(send, self.max_bytes)
