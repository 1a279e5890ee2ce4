"""A scripted WebSocket client for the tests: drives a session with the expert teacher."""

from __future__ import annotations

import json
from typing import Any

import numpy as np
from websockets.sync.client import ClientConnection

from interpretrt.carracing.teachers import expert_policy


def send(ws: ClientConnection, message: dict[str, Any]) -> dict[str, Any]:
    """Send one message and return the one reply."""
    ws.send(json.dumps(message))
    return receive(ws)


def receive(ws: ClientConnection) -> dict[str, Any]:
    return json.loads(ws.recv(timeout=30))


def expert_action(state: dict[str, Any]) -> list[float]:
    """The expert's action for a `state` reply (the session was opened with observations)."""
    observation = state["observation"]
    tiles = np.asarray(observation["tiles"], dtype=np.float32)[None]
    indicators = np.asarray(observation["indicators"], dtype=np.float32)[None]
    action = np.asarray(expert_policy(tiles, indicators), dtype=np.float64)[0]
    return np.clip(action, [-1.0, 0.0, 0.0], [1.0, 1.0, 1.0]).tolist()


def drive(ws: ClientConnection, state: dict[str, Any], steps: int) -> tuple[dict[str, Any],
                                                                              list[list[float]]]:
    """Drive `steps` steps from `state`; returns the last state and the actions sent."""
    sent = []
    for _ in range(steps):
        action = expert_action(state)
        sent.append(action)
        state = send(ws, {"type": "action", "action": action})
        assert state["type"] == "state", state
        if state["done"]:
            break
    return state, sent
