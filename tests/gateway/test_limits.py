"""Per-participant limits, through a real store, gateway and simulator started with small ones:
the number and total size of demonstrations, concurrent test drives, open live drives and the
tracks a participant may drive on; and the drive socket's answers to frames it cannot use."""

from __future__ import annotations

import contextlib
import json
import threading
import time
import uuid
from collections.abc import Iterator

import httpx
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

from interpretrt.store_api.client import StoreClient
from tests.gateway.conftest import EXPERIMENTER_KEY, STORE_TOKEN, ParticipantFactory, System
from tests.gateway.payloads import valid_npz

pytestmark = pytest.mark.slow

OCTET = {"Content-Type": "application/octet-stream"}
MAX_DEMONSTRATIONS = 3
MAX_DEMONSTRATION_BYTES = 60_000
PRACTICE = (1000, 1099)


@pytest.fixture(scope="module")
def limited(tmp_path_factory: pytest.TempPathFactory) -> Iterator[System]:
    system = System(tmp_path_factory.mktemp("limits"), gateway_env={
        "INTERPRET_GATEWAY_MAX_DEMONSTRATIONS": str(MAX_DEMONSTRATIONS),
        "INTERPRET_GATEWAY_MAX_DEMONSTRATION_BYTES": str(MAX_DEMONSTRATION_BYTES),
        "INTERPRET_GATEWAY_MAX_CONCURRENT_TEST_DRIVES": "1",
        "INTERPRET_GATEWAY_MAX_LIVE_DRIVES": "1",
        "INTERPRET_GATEWAY_TRACK_SEED": "3",
        "INTERPRET_GATEWAY_PRACTICE_TRACK_SEED_MIN": str(PRACTICE[0]),
        "INTERPRET_GATEWAY_PRACTICE_TRACK_SEED_MAX": str(PRACTICE[1]),
    })
    with system.store(), system.gateway(), system.simulator():
        yield system


@pytest.fixture(scope="module")
def people(limited: System) -> Iterator[ParticipantFactory]:
    admin = httpx.Client(base_url=limited.gateway_url + "/api/v1", timeout=30.0,
                         headers={"Authorization": f"Bearer {EXPERIMENTER_KEY}"})
    study = admin.post("/studies", json={"name": f"limits-{uuid.uuid4().hex[:8]}"}).json()
    factory = ParticipantFactory(limited, admin, study["id"])
    yield factory
    factory.close()
    admin.close()


def _ws(system: System, token: str) -> ClientConnection:
    url = system.gateway_url.replace("http://", "ws://") + f"/api/v1/drive?token={token}"
    return connect(url, open_timeout=30)


def _reply(ws: ClientConnection) -> dict:
    return json.loads(ws.recv(timeout=30))  # type: ignore[no-any-return]


def _refusal(system: System, token: str) -> tuple[dict, int | None]:
    """The `error` a socket the gateway refuses gets, and the code it is closed with."""
    with contextlib.suppress(ConnectionClosed), _ws(system, token) as ws:
        refused = _reply(ws)
        with pytest.raises(ConnectionClosed) as closed:
            ws.recv(timeout=30)
    return refused, None if closed.value.rcvd is None else closed.value.rcvd.code


def test_the_number_of_demonstrations_is_capped(people: ParticipantFactory) -> None:
    client = people("baseline")
    for seed in range(MAX_DEMONSTRATIONS):
        response = client.post("/demonstrations", content=valid_npz(5, seed), headers=OCTET)
        assert response.status_code == 201, response.text
    refused = client.post("/demonstrations", content=valid_npz(5, 99), headers=OCTET)
    assert refused.status_code == 409, refused.text
    error = refused.json()["error"]
    assert error["code"] == "demonstration_limit"
    assert f"({MAX_DEMONSTRATIONS})" in error["message"] and error["details"]["limit"] == 3
    assert len(client.get("/demonstrations").json()) == MAX_DEMONSTRATIONS


def test_the_total_size_of_demonstrations_is_capped(people: ParticipantFactory) -> None:
    client = people("interpret")
    big = valid_npz(100, 1)  # about 27 kB of random floats: two fit under 60 kB, three do not
    assert 20_000 < len(big) < MAX_DEMONSTRATION_BYTES / 2
    for seed in (1, 2):
        response = client.post("/demonstrations", content=valid_npz(100, seed), headers=OCTET)
        assert response.status_code == 201, response.text
    refused = client.post("/demonstrations", content=valid_npz(100, 3), headers=OCTET)
    assert refused.status_code == 413, refused.text
    error = refused.json()["error"]
    assert error["code"] == "demonstration_quota"
    assert f"{MAX_DEMONSTRATION_BYTES} bytes" in error["message"]
    assert len(client.get("/demonstrations").json()) == 2


def test_one_test_drive_at_a_time(limited: System, people: ParticipantFactory) -> None:
    from tests.simulator.policies import small_mlp_artifact

    client = people("baseline")
    with StoreClient(limited.env["INTERPRET_STORE_URL"], STORE_TOKEN) as store:
        policy = store.create_policy(client.participant_id,  # type: ignore[attr-defined]
                                     {"kind": "mlp"}, small_mlp_artifact())
    barrier = threading.Barrier(3)
    answers: list[httpx.Response] = []

    def drive() -> None:
        with httpx.Client(base_url=str(client.base_url), headers=client.headers,
                          timeout=120.0) as own:
            barrier.wait()
            answers.append(own.post("/rollouts", json={"policy_id": policy.id,
                                                       "max_steps": 1000}))

    threads = [threading.Thread(target=drive) for _ in range(3)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    statuses = sorted(answer.status_code for answer in answers)
    assert statuses[0] == 201 and 429 in statuses, [a.text[:200] for a in answers]
    refusal = next(answer for answer in answers if answer.status_code == 429).json()["error"]
    assert refusal["code"] == "test_drive_running" and "1 test drive" in refusal["message"]
    tested = client.get("/me").json()["tested_count"]
    assert tested == statuses.count(201)
    again = client.post("/rollouts", json={"policy_id": policy.id, "max_steps": 5})
    assert again.status_code == 201, again.text  # the place is free again


def test_one_live_drive_at_a_time(limited: System, people: ParticipantFactory) -> None:
    client = people("interpret")
    token = client.token  # type: ignore[attr-defined]
    with _ws(limited, token) as first:
        first.send(json.dumps({"type": "open"}))
        assert _reply(first)["type"] == "ready"
        refused, code = _refusal(limited, token)
        assert refused["type"] == "error" and refused["code"] == "drive_open"
        assert "1 live drive" in refused["message"] and code == 4429
    # The first one's place is free again once the gateway has ended its simulator session
    # (a moment after the client left): poll for it.
    deadline = time.monotonic() + 30
    while True:
        reply: dict = {"code": "drive_open", "closed": "before its reply"}  # refused, closed
        with contextlib.suppress(ConnectionClosed), _ws(limited, token) as third:
            third.send(json.dumps({"type": "open"}))
            reply = _reply(third)
            if reply["type"] == "ready":
                break
        assert reply["code"] == "drive_open" and time.monotonic() < deadline, reply
        time.sleep(0.2)


def test_only_the_study_track_and_practice_tracks_open(limited: System,
                                                       people: ParticipantFactory) -> None:
    client = people("interpret")
    with _ws(limited, client.token) as ws:  # type: ignore[attr-defined]
        for seed in (5, PRACTICE[1] + 1, 2**31, 2**63, -1, "3", True, None):
            ws.send(json.dumps({"type": "open", "track_seed": seed}))
            refused = _reply(ws)
            assert refused["type"] == "error" and refused["code"] == "bad_track_seed", refused
            assert "the study's track (3)" in refused["message"]
            assert f"{PRACTICE[0]} to {PRACTICE[1]}" in refused["message"]
        ws.send(json.dumps({"type": "open", "track_seed": PRACTICE[0] + 7}))
        ready = _reply(ws)
        assert ready["type"] == "ready" and ready["track_seed"] == PRACTICE[0] + 7
        for _ in range(5):
            ws.send(json.dumps({"type": "action", "action": [0.0, 0.5, 0.0]}))
            assert _reply(ws)["type"] == "state"
        ws.send(json.dumps({"type": "stop"}))
        stopped = _reply(ws)
    assert stopped["type"] == "stopped" and stopped["demonstration"] is not None
    assert stopped["stored_demonstration"] is None
    assert "practice drives are never stored" in stopped["store_error"]
    assert client.get("/demonstrations").json() == []


def test_frames_the_socket_cannot_use_get_an_error_and_the_drive_goes_on(
        limited: System, people: ParticipantFactory) -> None:
    client = people("interpret")
    with _ws(limited, client.token) as ws:  # type: ignore[attr-defined]
        ws.send(b"\x00\x01binary")
        refused = _reply(ws)
        assert refused["type"] == "error" and refused["code"] == "bad_message"
        assert "binary frames" in refused["message"]
        for frame in ("[" * 100_000 + "]" * 100_000,
                      '{"type": "open", "x": ' + "[" * 50 + "]" * 50 + "}",
                      '{"type": "open", "start": {"speed": 1' + "0" * 5000 + "}}"):
            ws.send(frame)
            refused = _reply(ws)
            assert refused["type"] == "error" and refused["code"] == "bad_json", refused
        ws.send(json.dumps({"type": "open", "start": {"speed": 10**400}}))
        refused = _reply(ws)
        assert refused["type"] == "error" and refused["code"] == "bad_start", refused
        ws.send(json.dumps({"type": "open"}))
        ready = _reply(ws)
        assert ready["type"] == "ready" and ready["track_seed"] == 3
        ws.send(json.dumps({"type": "action", "action": [0.0, 0.5, 0.0]}))
        assert _reply(ws)["type"] == "state"
        ws.send(json.dumps({"type": "stop"}))
        stopped = _reply(ws)
    assert stopped["stored_demonstration"]["length"] == 1  # the study's track is stored


def test_an_overlong_token_is_4401(limited: System) -> None:
    for token in ("t" * 257, "t" * 5000, "%00abc"):
        refused, code = _refusal(limited, token)
        assert refused["code"] == "unauthorized" and code == 4401
