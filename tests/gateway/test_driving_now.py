"""One live drive at a time per participant, through a real gateway and simulator: a second
socket that starts driving is refused with `driving_elsewhere` and close code 4409, records
nothing, and the participant can drive again once the first drive is over. Opening a socket to
read the track (what every page does) is no drive and is never refused."""

from __future__ import annotations

import contextlib
import json
import time
from collections.abc import Iterator

import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

from interpretrt.gateway.driving_now import CLOSE_DRIVING_ELSEWHERE, DrivingNow
from tests.gateway.conftest import ParticipantFactory, System

pytestmark = pytest.mark.slow

ACTION = json.dumps({"type": "action", "action": [0.0, 0.3, 0.0]})


@contextlib.contextmanager
def _ready(system: System, token: str) -> Iterator[ClientConnection]:
    """A drive socket past its `ready`. The gateway frees a closed socket's place (of
    `max_live_drives`) just after the close handshake, so a `drive_open` refusal is retried."""
    url = system.gateway_url.replace("http://", "ws://") + f"/api/v1/drive?token={token}"
    deadline = time.monotonic() + 30
    while True:
        with connect(url, open_timeout=30) as ws:
            try:
                ws.send(json.dumps({"type": "open", "start": {"tile": 5, "speed": 20.0}}))
                ready = json.loads(ws.recv(timeout=30))
            except ConnectionClosed:
                ready = {"code": "drive_open"}  # refused before the open was read
            if ready.get("code") != "drive_open" or time.monotonic() > deadline:
                assert ready["type"] == "ready", ready
                yield ws
                return
        time.sleep(0.1)


def _step(ws: ClientConnection) -> dict:
    ws.send(ACTION)
    return json.loads(ws.recv(timeout=30))  # type: ignore[no-any-return]


def _refused(ws: ClientConnection) -> tuple[dict, int | None]:
    """The reply to a first action on a socket that must be refused, and its close code."""
    reply = _step(ws)
    with pytest.raises(ConnectionClosed) as closed:
        ws.recv(timeout=30)
    return reply, None if closed.value.rcvd is None else closed.value.rcvd.code


def test_a_second_tab_cannot_drive_while_the_first_does(
        system: System, simulator: str, participants: ParticipantFactory) -> None:
    client = participants("interpret")
    token = client.token  # type: ignore[attr-defined]
    with _ready(system, token) as first:
        for _ in range(5):
            assert _step(first)["type"] == "state"
        # A page reading the track opens and stops without driving: never refused.
        with _ready(system, token) as probe:
            probe.send(json.dumps({"type": "stop"}))
            assert json.loads(probe.recv(timeout=30))["type"] == "stopped"

        with _ready(system, token) as second:
            reply, code = _refused(second)
        assert reply["type"] == "error" and reply["code"] == "driving_elsewhere", reply
        assert "already driving in another tab or window" in reply["message"]
        assert code == CLOSE_DRIVING_ELSEWHERE
        # The first drive went on undisturbed and is stored whole; the refused one stored nothing.
        assert _step(first)["type"] == "state"
        first.send(json.dumps({"type": "stop"}))
        stopped = json.loads(first.recv(timeout=30))
    assert stopped["stored_demonstration"]["length"] == 6, stopped
    assert [d["length"] for d in client.get("/demonstrations").json()] == [6]

    # Once the first drive is over, a new tab may drive.
    with _ready(system, token) as again:
        assert _step(again)["type"] == "state"
        again.send(json.dumps({"type": "stop"}))
        assert json.loads(again.recv(timeout=30))["type"] == "stopped"


def test_other_participants_drive_at_the_same_time(
        system: System, simulator: str, participants: ParticipantFactory) -> None:
    one, other = participants("interpret"), participants("baseline")
    with _ready(system, one.token) as a, _ready(system, other.token) as b:  # type: ignore[attr-defined]
        assert _step(a)["type"] == "state" and _step(b)["type"] == "state"


def test_the_claim_belongs_to_the_socket_that_drives() -> None:
    registry = DrivingNow()
    first, second = object(), object()
    assert registry.refusal(7, second, '{"type": "open"}') is None  # opening is not driving
    assert registry.refusal(7, first, ACTION) is None
    assert registry.refusal(7, first, '{"type": "reset"}') is None  # its own drive goes on
    assert "driving_elsewhere" in (registry.refusal(7, second, '{"type": "reset"}') or "")
    assert registry.refusal(8, second, ACTION) is None  # another participant
    registry.release(7, second)  # a refused socket releases nothing
    assert registry.driving(7)
    registry.release(7, first)
    assert not registry.driving(7)
    assert registry.refusal(7, second, ACTION) is None
