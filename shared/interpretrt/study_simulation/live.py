"""One live drive through the gateway's WebSocket (`/api/v1/drive`), as the browser's driving page
does it, with a `LaypersonDriver` at the controls.

The driver acts on the observation the simulator sends with each state (`"observations": true`),
one action per message, as fast as the server answers. The drive ends when the episode does (lap
complete, the 40 s cutoff, or hopeless), when the driver stops early (a stretch of road), or —
a practice lap, as the practice page does it — once the readouts show the share of the lap the
gate asks for; then `stop` saves it and the gateway measures (practice) or stores (the study's
track) the recording.
"""

from __future__ import annotations

import asyncio
import json
from dataclasses import dataclass
from typing import Any

import numpy as np
from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed, InvalidStatus

from interpretrt.carracing.start import StartConfig
from interpretrt.study_simulation.client import StepFailed
from interpretrt.study_simulation.driver import LaypersonDriver


@dataclass
class LiveDrive:
    #: The track the session drove on (from `ready`).
    track_seed: int
    steps: int
    #: The episode's metrics when it ended on its own (None when the driver stopped early).
    episode: dict[str, Any] | None
    #: The `stopped` reply, with the gateway's additions (`stored_demonstration`, `practice`).
    stopped: dict[str, Any]


def ws_url(base_url: str) -> str:
    base = base_url.rstrip("/")
    scheme, rest = ("wss://", base[8:]) if base.startswith("https://") else ("ws://", base[7:])
    return f"{scheme}{rest}/api/v1/drive"


async def _receive(ws: ClientConnection, who: str, step: str, timeout_s: float,
                   waiting_for: str) -> dict[str, Any]:
    try:
        async with asyncio.timeout(timeout_s):
            raw = await ws.recv()
    except TimeoutError:
        raise StepFailed(who, step, f"the drive socket sent no {waiting_for} within "
                         f"{timeout_s:.0f} s") from None
    except ConnectionClosed as closed:
        reason = closed.rcvd.reason if closed.rcvd else "no close frame"
        raise StepFailed(who, step, f"the drive socket closed while waiting for {waiting_for} "
                         f"({reason})") from None
    message = json.loads(raw)
    if not isinstance(message, dict):
        raise StepFailed(who, step, f"the drive socket sent {raw!r:.200} instead of an object")
    if message.get("type") == "error":
        raise StepFailed(who, step, f"the drive socket refused: {message.get('message')}",
                         code=str(message.get("code")))
    return message


#: Progress (of 1000 per lap) past the gate's share before a practice lap is stopped, as the
#: practice page does (its PAST_THE_LINE).
PAST_THE_LINE = 1.0


def covered(state: dict[str, Any], dt: float) -> float:
    """Progress so far (1000 per lap) from a state's readouts: average speed x time."""
    return float(state["readouts"]["average_speed"]) * int(state["step"]) * dt


async def drive_live(base_url: str, token: str, driver: LaypersonDriver, *, who: str, step: str,
                     seed: int, track_seed: int | None = None,
                     start: StartConfig | None = None, max_steps: int = 1000,
                     stop_at_share: float | None = None,
                     timeout_s: float = 60.0) -> LiveDrive:
    """Open a session (the study's track when `track_seed` is None), drive it, stop it; with
    `stop_at_share`, stop once that share of the lap is covered."""
    opening: dict[str, Any] = {"type": "open", "observations": True}
    if track_seed is not None:
        opening["track_seed"] = track_seed
    if start is not None:
        opening["start"] = start.to_dict()
    try:
        async with connect(ws_url(base_url), additional_headers={
                "Authorization": f"Bearer {token}"}, open_timeout=timeout_s,
                max_size=2**23) as ws:
            await ws.send(json.dumps(opening))
            ready = await _receive(ws, who, step, timeout_s, "'ready' after 'open'")
            driver.reset(seed)
            state, steps = ready["state"], 0
            dt = float(ready.get("dt") or 0.04)
            goal = None if stop_at_share is None else stop_at_share * 1000 + PAST_THE_LINE
            while steps < max_steps and not state["done"] and not driver.wants_to_stop(steps):
                if goal is not None and covered(state, dt) >= goal:
                    break
                seen = state["observation"]
                action = driver.act(np.asarray(seen["tiles"], np.float32),
                                    np.asarray(seen["indicators"], np.float32))
                await ws.send(json.dumps({"type": "action",
                                          "action": [round(float(v), 4) for v in action]}))
                state = await _receive(ws, who, step, timeout_s, f"the state after step {steps}")
                steps += 1
            await ws.send(json.dumps({"type": "stop"}))
            stopped = await _until_stopped(ws, who, step, timeout_s)
    except (OSError, InvalidStatus) as error:
        raise StepFailed(who, step, f"could not open the drive socket at {ws_url(base_url)}: "
                         f"{error}") from None
    return LiveDrive(track_seed=int(ready["track_seed"]), steps=steps,
                     episode=state.get("episode") if state["done"] else None, stopped=stopped)


async def _until_stopped(ws: ClientConnection, who: str, step: str,
                         timeout_s: float) -> dict[str, Any]:
    """Read past `saved` (and any late state) to the `stopped` reply."""
    for _ in range(10):
        message = await _receive(ws, who, step, timeout_s, "'stopped' after 'stop'")
        if message.get("type") == "stopped":
            return message
    raise StepFailed(who, step, "the drive socket did not answer 'stop' with 'stopped'")
