"""A rollout streamed while it is computed: `POST /v1/rollouts/stream` answers NDJSON.

One JSON object a line, in order:

* `{"type": "start", "max_steps": N, "dt": 0.04}` as soon as the request is accepted;
* `{"type": "step", "step": i, "x", "y", "angle", "speed", "average_speed",
  "distance_to_centre", "road_angle"}` for each state as the simulator drives it (the state in
  which action `i` was chosen, i.e. row `i` of the trajectory);
* then exactly one of `{"type": "result", "trajectory": {...}}` (the very trajectory that
  `POST /v1/rollouts` answers for the same request) or `{"type": "error", "status": 422,
  "error": {"code", "message", "details"}}` (the shared error envelope, for a failure after the
  stream began: a policy that returns a bad action, a sandbox limit).

A request that is wrong before anything runs (a bad field, a start past the track's end) gets
the ordinary 422 instead of a stream. A client that goes away stops the drive: the next state
the drive reports raises `DriveAbandoned` (the sandbox child is killed).
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
from collections.abc import AsyncIterator, Callable
from typing import Any

import anyio
from fastapi.exceptions import RequestValidationError

from interpretrt.carracing.rollout import STEP_SECONDS, STREAMED_STATE
from interpretrt.http_errors import readable_validation_errors, validation_message

log = logging.getLogger(__name__)

MEDIA_TYPE = "application/x-ndjson"
StepCallback = Callable[[list[float]], None]
_DRIVING: set[asyncio.Future[None]] = set()


class DriveAbandoned(Exception):
    """The client of a streamed rollout went away: stop driving."""


def step_line(values: list[float]) -> dict[str, Any]:
    """A `step` line from a reported state (`[step, *STREAMED_STATE]`), rounded as the stored
    trajectory's JSON is (`Trajectory.to_dict`)."""
    line: dict[str, Any] = {"type": "step", "step": int(values[0])}
    digits = {"angle": 4, "speed": 2}
    for name, value in zip(STREAMED_STATE, values[1:], strict=True):
        line[name] = round(float(value), digits.get(name, 3))
    return line


def error_line(error: BaseException) -> dict[str, Any]:
    """The error envelope of a failure after the stream began (the 422 it would have been)."""
    if isinstance(error, RequestValidationError):
        details = readable_validation_errors(error.errors())
        return {"type": "error", "status": 422, "error": {
            "code": "invalid_request", "message": validation_message(details, "/docs"),
            "details": details}}
    log.error("streamed rollout failed", exc_info=error)
    return {"type": "error", "status": 500, "error": {
        "code": "internal_error", "message": "the simulator failed on this drive; the error is "
        "in its log", "details": None}}


def _encoded(line: dict[str, Any]) -> bytes:
    return json.dumps(line, separators=(",", ":")).encode() + b"\n"


async def stream_lines(work: Callable[[StepCallback], dict[str, Any]],
                       max_steps: int) -> AsyncIterator[bytes]:
    """Run `work(on_step)` (a blocking drive) in a thread and yield its NDJSON lines.

    The steps that arrived since the last write go out together, so a slow client or a busy
    event loop never holds the drive back."""
    loop = asyncio.get_running_loop()
    queue: asyncio.Queue[tuple[str, Any]] = asyncio.Queue()
    abandoned = threading.Event()

    # Steps wait in `pending` until the loop takes them: one wake-up of the loop per batch of
    # steps, not per step, so the drive's thread and the loop do not take turns at every step.
    pending: list[list[float]] = []
    lock = threading.Lock()

    def take_pending() -> None:
        with lock:
            items = pending[:]
            pending.clear()
        for values in items:
            queue.put_nowait(("step", values))

    def on_step(values: list[float]) -> None:
        if abandoned.is_set():
            raise DriveAbandoned
        with lock:
            pending.append(values)
            wake = len(pending) == 1
        if wake:
            loop.call_soon_threadsafe(take_pending)

    def run() -> None:
        try:
            outcome: tuple[str, Any] = ("result", work(on_step))
        except DriveAbandoned:
            return
        except Exception as error:  # noqa: BLE001 - every failure becomes the error line
            outcome = ("error", error)
        if not abandoned.is_set():
            loop.call_soon_threadsafe(queue.put_nowait, outcome)

    # anyio's thread pool, the one FastAPI runs the plain rollout route in (the loop's default
    # executor has only a few threads); the task is kept until the drive ends, even when the
    # client left first, so it is not collected mid-drive.
    driving = asyncio.ensure_future(anyio.to_thread.run_sync(run))
    _DRIVING.add(driving)
    driving.add_done_callback(_DRIVING.discard)
    yield _encoded({"type": "start", "max_steps": max_steps, "dt": STEP_SECONDS})
    try:
        while True:
            items = [await queue.get()]
            while not queue.empty():
                items.append(queue.get_nowait())
            lines, finished = [], False
            for kind, value in items:
                if kind == "step":
                    lines.append(_encoded(step_line(value)))
                elif kind == "result":
                    lines.append(_encoded({"type": "result", "trajectory": value}))
                    finished = True
                else:
                    lines.append(_encoded(error_line(value)))
                    finished = True
            yield b"".join(lines)
            if finished:
                return
    finally:
        abandoned.set()
