"""The relay of a streamed test drive: the simulator's NDJSON lines on to the browser.

`open_simulator_stream` starts `POST /v1/rollouts/stream` and turns a refusal that comes before
the stream (the simulator's 422, an outage) into the `ApiError` that `POST /rollouts` answers.
`relay` then passes the `start` and `step` lines on as they come, stores the drive when the
simulator's `result` arrives, and ends with one of

* `{"type": "result", "rollout": {...}}`: the stored rollout, as `POST /rollouts` answers it;
* `{"type": "error", "status": ..., "error": {"code", "message", "details"}}`: the error
  `POST /rollouts` would have answered (the body's status is in the line: the HTTP status was
  sent with the first line).

A browser that goes away closes the simulator's stream, which stops the drive there.
"""

from __future__ import annotations

import json
import logging
import weakref
from collections.abc import AsyncIterator, Awaitable, Callable
from typing import Any

import httpx

from interpretrt.gateway.errors import ApiError, store_failure
from interpretrt.store_api.errors import StoreError

log = logging.getLogger(__name__)

MEDIA_TYPE = "application/x-ndjson"
STREAM_DESCRIPTION = ("NDJSON: a `start` line (`max_steps`, `dt`), one `step` line per state "
                      "(`step`, `x`, `y`, `angle`, `speed`, `average_speed`, "
                      "`distance_to_centre`, `road_angle`), then `result` (`rollout`: the "
                      "stored rollout) or `error` (`status`, `error`)")
#: The longest line the relay accepts from the simulator (a 1000-step result is ~100 kB).
MAX_LINE_BYTES = 4 * 1024 * 1024
_RELAYED = frozenset({"start", "step"})


def simulator_message(response: httpx.Response) -> str:
    """The message of a simulator error (every service answers in the shared envelope)."""
    try:
        body = response.json()
    except ValueError:
        return response.text[:300]
    if isinstance(body, dict) and isinstance(body.get("error"), dict):
        return str(body["error"].get("message", body["error"]))
    return str(body)[:300]


def simulator_refusal(status: int, message: str) -> ApiError:
    """The gateway's error for a simulator's refusal of a test drive."""
    if status == 422:
        return ApiError(422, "invalid_start", message, {"from": "simulator"})
    return ApiError(502, "upstream_error", f"the simulator failed the test drive: {message}")


async def open_simulator_stream(client: httpx.AsyncClient,
                                body: dict[str, Any]) -> httpx.Response:
    """The simulator's streamed rollout, its status checked; the caller closes it."""
    try:
        response = await client.send(client.build_request(
            "POST", "/v1/rollouts/stream", json=body), stream=True)
    except httpx.TransportError as error:
        raise ApiError(503, "unavailable", f"the simulator does not answer: {error}") from error
    if response.status_code >= 400:
        try:
            await response.aread()
        finally:
            await response.aclose()
        raise simulator_refusal(response.status_code, simulator_message(response))
    return response


async def _stored(record: Callable[[dict[str, Any]], Awaitable[dict[str, Any]]],
                  line: dict[str, Any]) -> dict[str, Any]:
    """The stored drive's view; a store refusal becomes the `ApiError` a plain request gets."""
    try:
        return await record(line["trajectory"])
    except StoreError as error:
        raise store_failure(error) or ApiError(error.status, error.code, error.message,
                                               error.details) from error


def _line(body: dict[str, Any]) -> bytes:
    return json.dumps(body, separators=(",", ":")).encode() + b"\n"


def _error(error: ApiError) -> bytes:
    return _line({"type": "error", "status": error.status, "error": {
        "code": error.code, "message": error.message, "details": error.details}})


class RelayedDrive:
    """One streamed drive's relay and its cleanup (free the participant's test-drive place,
    close the simulator's stream), run once however the response ends: at the end of the lines,
    from the response's background task (a browser gone before the first line), or when a
    generator that never started is collected."""

    def __init__(self, upstream: httpx.Response,
                 record: Callable[[dict[str, Any]], Awaitable[dict[str, Any]]],
                 release: Callable[[], None]) -> None:
        self.upstream = upstream
        self.record = record
        self._release = release
        self._released = False

    def lines(self) -> AsyncIterator[bytes]:
        stream = relay(self.upstream, self.record, self.close)
        weakref.finalize(stream, self._release_once)
        return stream

    def _release_once(self) -> None:
        if not self._released:
            self._released = True
            self._release()

    async def close(self) -> None:
        self._release_once()
        await self.upstream.aclose()


async def relay(upstream: httpx.Response,
                record: Callable[[dict[str, Any]], Awaitable[dict[str, Any]]],
                close: Callable[[], Awaitable[None]]) -> AsyncIterator[bytes]:
    """The lines for the browser; `record(trajectory)` stores the drive and returns its view;
    `close()` runs however the lines end."""
    try:
        buffer = b""
        async for chunk in upstream.aiter_raw():
            buffer += chunk
            *complete, buffer = buffer.split(b"\n")
            if len(buffer) > MAX_LINE_BYTES:
                raise ApiError(502, "upstream_error", "the simulator sent a line too long "
                               "to be a test drive")
            out = []
            for raw in complete:
                if not raw.strip():
                    continue
                line = json.loads(raw)
                kind = line.get("type") if isinstance(line, dict) else None
                if kind in _RELAYED:
                    out.append(raw + b"\n")  # as the simulator wrote it
                elif kind == "result":
                    if out:
                        yield b"".join(out)
                    yield _line({"type": "result", "rollout": await _stored(record, line)})
                    return
                elif kind == "error":
                    error = line.get("error") or {}
                    if out:
                        yield b"".join(out)
                    yield _error(simulator_refusal(int(line.get("status") or 500),
                                                   str(error.get("message", "no reason given"))))
                    return
            if out:
                yield b"".join(out)
        raise ApiError(502, "upstream_error", "the simulator stopped the test drive before "
                       "it finished (it may have restarted); try again")
    except ApiError as error:
        yield _error(error)
    except httpx.TransportError as error:
        yield _error(ApiError(503, "unavailable", f"the simulator stopped answering during "
                              f"the test drive ({error}); try again"))
    except (ValueError, KeyError, TypeError) as error:  # not JSON, or a line of the wrong shape
        log.error("a streamed test drive got a malformed line from the simulator: %s", error)
        yield _error(ApiError(502, "upstream_error", "the simulator sent something that is "
                              "not a test drive; try again"))
    finally:
        await close()
