"""Live driving over a real WebSocket against the simulator running as a uvicorn process."""

from __future__ import annotations

import json
import socket
import time

import httpx
import numpy as np
import pytest
from websockets.sync.client import connect

from interpretrt.demonstration import Demonstration
from interpretrt.simulator.protocol import PROTOCOL_VERSION
from tests.simulator.conftest import RunningSimulator
from tests.simulator.driving import drive, receive, send

TRACK = 5


def _open(ws, **extra) -> dict:
    ready = send(ws, {"type": "open", "protocol": PROTOCOL_VERSION, "track_seed": TRACK,
                      "observations": True, **extra})
    assert ready["type"] == "ready", ready
    return ready


def _download(simulator: RunningSimulator, demonstration_id: str) -> Demonstration:
    response = httpx.get(f"{simulator.base_url}/v1/demonstrations/{demonstration_id}")
    assert response.status_code == 200
    return Demonstration.from_npz(response.content)


def test_open_drive_reset_stop_saves_downloadable_demonstrations(
    simulator: RunningSimulator,
) -> None:
    with connect(simulator.ws_url) as ws:
        ready = _open(ws)
        track = ready["track"]
        assert track["n_tiles"] == len(track["tiles"]) > 100
        assert len(track["tiles"][0]) == 4  # quads of (x, y)
        state = ready["state"]
        assert set(state["readouts"]) == {"speed", "average_speed", "distance_to_centre", "angle"}
        assert state["car"]["speed"] == pytest.approx(40.0, abs=1.0)
        state, first_actions = drive(ws, state, 30)
        assert state["step"] == 30 and state["recorded"] == 30
        assert state["readouts"]["average_speed"] > 0  # the expert makes progress

        ws.send(json.dumps({"type": "reset", "start": {"tile": 10, "speed": 0.0}}))
        saved, again = receive(ws), receive(ws)
        assert saved["type"] == "saved" and saved["steps"] == 30
        assert again["type"] == "ready" and "track" not in again  # the track is sent once
        assert again["start"]["tile"] == 10 and again["state"]["step"] == 0

        state, second_actions = drive(ws, again["state"], 12)
        stopped = send(ws, {"type": "stop"})
        assert stopped["type"] == "stopped"
        assert stopped["demonstrations"] == [saved["demonstration"], stopped["demonstration"]]

    first = _download(simulator, saved["demonstration"])
    assert len(first) == 30 and first.track_seed == TRACK and first.source == "human"
    np.testing.assert_allclose(first.actions, np.asarray(first_actions, np.float32))
    assert first.tiles.shape == (30, 8, 7)
    second = _download(simulator, stopped["demonstration"])
    assert len(second) == 12 and second.start.tile == 10 and second.start.speed == 0.0
    np.testing.assert_allclose(second.actions, np.asarray(second_actions, np.float32))
    session = httpx.get(f"{simulator.base_url}/v1/sessions/{ready['session']}").json()
    assert session["state"] == "closed" and len(session["demonstrations"]) == 2


def test_disconnect_mid_drive_keeps_the_recording(simulator: RunningSimulator) -> None:
    with connect(simulator.ws_url) as ws:
        ready = _open(ws)
        drive(ws, ready["state"], 15)
        # the client vanishes: no stop message, no closing handshake
        ws.socket.shutdown(socket.SHUT_RDWR)
        ws.socket.close()
    url = f"{simulator.base_url}/v1/sessions/{ready['session']}"
    deadline = time.monotonic() + 10
    while (record := httpx.get(url).json())["state"] == "open" and time.monotonic() < deadline:
        time.sleep(0.05)
    assert record["state"] == "closed"
    (kept,) = record["demonstrations"]
    assert len(_download(simulator, kept)) == 15


def test_bad_actions_are_refused_and_the_session_goes_on(simulator: RunningSimulator) -> None:
    with connect(simulator.ws_url) as ws:
        _open(ws)
        bad = [[2.0, 0.0, 0.0], [0.0, -0.1, 0.0], [0.0, 0.5], [0.0, "fast", 0.0], None,
               [0.0, 0.0, 0.0, 0.0]]
        for action in bad:
            reply = send(ws, {"type": "action", "action": action})
            assert reply["type"] == "error" and reply["field"] == "action", reply
            assert reply["code"] == "bad_action"
        ws.send('{"type": "action", "action": [NaN, 0.5, 0.0]}')
        reply = receive(ws)
        assert reply["type"] == "error" and "finite" in reply["message"]
        reply = send(ws, {"type": "jump"})
        assert reply["code"] == "unknown_type"
        ws.send("not json")
        assert receive(ws)["code"] == "bad_json"
        state = send(ws, {"type": "action", "action": [0.0, 0.5, 0.0]})
        assert state["type"] == "state" and state["step"] == 1 and state["recorded"] == 1
        assert send(ws, {"type": "stop"})["type"] == "stopped"


def test_bad_track_seed_or_start_is_refused_and_open_can_be_retried(
    simulator: RunningSimulator,
) -> None:
    with connect(simulator.ws_url) as ws:
        for seed in (-1, "five", 2**40, None):
            reply = send(ws, {"type": "open", "track_seed": seed})
            assert reply["code"] == "bad_track_seed" and reply["field"] == "track_seed"
        for start in ({"lateral_offset": 3.0}, {"tile": 100_000}, {"warp": 1},
                      {"tile": 3, "fraction": 0.5}):
            reply = send(ws, {"type": "open", "track_seed": TRACK, "start": start})
            assert reply["code"] == "bad_start" and reply["field"] == "start", reply
        assert send(ws, {"type": "action", "action": [0, 0, 0]})["code"] == "not_open"
        ready = _open(ws, start={"fraction": 0.5, "speed": 20.0})
        reply = send(ws, {"type": "reset", "start": {"tile": 100_000}})
        assert reply["code"] == "bad_start"
        state = send(ws, {"type": "action", "action": [0.0, 0.2, 0.0]})
        assert state["type"] == "state" and state["step"] == 1
        assert ready["start"]["fraction"] == 0.5
        stopped = send(ws, {"type": "stop"})
        assert stopped["demonstration"] is not None


def test_a_finished_episode_refuses_actions_until_reset(simulator: RunningSimulator) -> None:
    with connect(simulator.ws_url) as ws:
        _open(ws, start={"speed": 0.0})
        state: dict = {}
        for _ in range(400):  # standing on the brake: ended as hopeless after 10 s (250 steps)
            state = send(ws, {"type": "action", "action": [0.0, 0.0, 1.0]})
            if state["done"]:
                break
        assert state["done"] and state["episode"]["ended_early"]
        assert state["episode"]["steps"] == state["step"] == state["recorded"]
        refused = send(ws, {"type": "action", "action": [0.0, 0.0, 1.0]})
        assert refused["code"] == "episode_over"
        ws.send(json.dumps({"type": "reset", "discard": True}))
        ready = receive(ws)  # discarded: no `saved`
        assert ready["type"] == "ready" and ready["state"]["step"] == 0
        stopped = send(ws, {"type": "stop"})
        assert stopped["demonstration"] is None and stopped["demonstrations"] == []


def test_frames_it_cannot_use_get_an_error_and_the_session_goes_on(
    simulator: RunningSimulator,
) -> None:
    with connect(simulator.ws_url) as ws:
        ws.send(b"\x00\x01not text")
        refused = receive(ws)
        assert refused["type"] == "error" and refused["code"] == "bad_message"
        assert "binary frames" in refused["message"]
        for frame, code in (("[" * 100_000 + "]" * 100_000, "bad_json"),
                            ('{"type": "open", "x": ' + "[" * 40 + "]" * 40 + "}", "bad_json"),
                            ('{"type": "open", "track_seed": 1' + "0" * 5000 + "}", "bad_json"),
                            (json.dumps({"type": "open", "track_seed": TRACK,
                                         "start": {"speed": 10**400}}), "bad_start"),
                            (json.dumps({"type": "open", "track_seed": TRACK,
                                         "start": {"tile": 2**63}}), "bad_start"),
                            (json.dumps({"type": "open", "track_seed": 2**63}),
                             "bad_track_seed")):
            ws.send(frame)
            refused = receive(ws)
            assert refused["type"] == "error" and refused["code"] == code, (frame[:40], refused)
        ready = _open(ws)
        state, _ = drive(ws, ready["state"], 3)
        assert state["recorded"] == 3
        assert send(ws, {"type": "stop"})["type"] == "stopped"
