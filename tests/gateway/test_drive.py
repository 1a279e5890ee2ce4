"""Live driving through the gateway: the simulator's WebSocket behind the participant token, and
each finished demonstration stored for that participant (also when the client just drops)."""

from __future__ import annotations

import json
import time

import httpx
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

from tests.gateway.conftest import EXPERIMENTER_KEY, ParticipantFactory, System

pytestmark = pytest.mark.slow


def _ws_url(system: System, token: str | None = None) -> str:
    url = system.gateway_url.replace("http://", "ws://") + "/api/v1/drive"
    return url if token is None else f"{url}?token={token}"


def _drive(ws: ClientConnection, steps: int) -> None:
    ws.send(json.dumps({"type": "open", "start": {"tile": 5, "speed": 20.0}}))
    ready = json.loads(ws.recv(timeout=30))
    assert ready["type"] == "ready", ready
    assert ready["track_seed"] == 0  # the gateway filled in the study's track
    for _ in range(steps):
        ws.send(json.dumps({"type": "action", "action": [0.0, 0.3, 0.0]}))
        assert json.loads(ws.recv(timeout=30))["type"] == "state"


def test_drive_and_stop_stores_the_demonstration(system: System, simulator: str,
                                                 participants: ParticipantFactory) -> None:
    client = participants("interpret")
    headers = {"Authorization": f"Bearer {client.token}"}  # type: ignore[attr-defined]
    with connect(_ws_url(system), additional_headers=headers) as ws:
        _drive(ws, 25)
        ws.send(json.dumps({"type": "action", "action": [0.0, 2.0, 0.0]}))
        refused = json.loads(ws.recv(timeout=30))
        assert refused["type"] == "error" and refused["code"] == "bad_action"
        ws.send(json.dumps({"type": "stop"}))
        stopped = json.loads(ws.recv(timeout=30))
    assert stopped["type"] == "stopped", stopped
    stored = stopped["stored_demonstration"]
    assert stored["length"] == 25 and stored["participant_id"] == client.participant_id  # type: ignore[attr-defined]
    assert [d["id"] for d in client.get("/demonstrations").json()] == [stored["id"]]


def test_messages_after_stop_do_not_swallow_the_stopped_reply(
        system: System, simulator: str, participants: ParticipantFactory) -> None:
    client = participants("interpret")
    with connect(_ws_url(system, client.token)) as ws:  # type: ignore[attr-defined]
        _drive(ws, 10)
        ws.send(json.dumps({"type": "stop"}))
        for _ in range(10):  # a page still sending its 25 Hz actions for a moment
            time.sleep(0.04)
            try:
                ws.send(json.dumps({"type": "action", "action": [0.0, 0.3, 0.0]}))
            except ConnectionClosed:
                break
        replies = []
        try:
            while True:
                replies.append(json.loads(ws.recv(timeout=30)))
        except ConnectionClosed:
            pass
    stopped = [reply for reply in replies if reply["type"] == "stopped"]
    assert len(stopped) == 1, replies
    assert stopped[0]["stored_demonstration"]["length"] == 10


def test_a_dropped_client_keeps_its_drive(system: System, simulator: str,
                                          participants: ParticipantFactory) -> None:
    client = participants("baseline")
    with connect(_ws_url(system, client.token)) as ws:  # type: ignore[attr-defined]
        _drive(ws, 12)
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline:
        demos = client.get("/demonstrations").json()
        if demos:
            break
        time.sleep(0.2)
    assert [d["length"] for d in demos] == [12]


@pytest.mark.parametrize(("token", "close_code"), [(None, 4401), ("wrong", 4401),
                                                   (EXPERIMENTER_KEY, 4403)])
def test_drive_refuses_bad_tokens(system: System, token: str | None, close_code: int) -> None:
    with connect(_ws_url(system, token)) as ws:
        message = json.loads(ws.recv(timeout=10))
        assert message["type"] == "error"
        with pytest.raises(ConnectionClosed) as closed:
            ws.recv(timeout=10)
    assert closed.value.rcvd is not None and closed.value.rcvd.code == close_code


def test_plain_http_on_the_drive_route_gets_the_error_shape(
        system: System) -> None:
    response = httpx.get(system.gateway_url + "/api/v1/drive")
    assert response.status_code in (400, 404, 405, 426)
    assert "error" in response.json()
