"""A live drive survives its gateway: the gateway process is SIGKILLed mid-drive (real store,
simulator and gateway processes) and the drive is in the store exactly once, attributed to its
participant, with the steps driven, marked cut off as a dropped connection is — and no copy is
left in the simulator's folder. Also: the two roads into the store (the gateway's and the
simulator's) make one demonstration; the simulator's sweep stores a drive its gateway never
did; a store that is down when the gateway dies gets the drive once it is back; an owner claim
the gateway did not sign is refused; practice drives are never stored."""

from __future__ import annotations

import json
import math
import time
import uuid
from collections.abc import Iterator
from typing import Any

import httpx
import numpy as np
import pytest
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

from interpretrt.demonstration import Demonstration
from interpretrt.drive_owner import owner_claim
from interpretrt.store_api import schemas as s
from tests.gateway.conftest import EXPERIMENTER_KEY, STORE_TOKEN, ParticipantFactory
from tests.gateway.crash_system import GRACE_S, INTERVAL_S, CrashSystem, wait_for

pytestmark = pytest.mark.slow

@pytest.fixture(scope="module")
def crash(tmp_path_factory: pytest.TempPathFactory) -> Iterator[CrashSystem]:
    system = CrashSystem(tmp_path_factory.mktemp("drive-durability"))
    system.start()
    try:
        yield system
    finally:
        system.stop()


@pytest.fixture(scope="module")
def participants(crash: CrashSystem) -> Iterator[ParticipantFactory]:
    headers = {"Authorization": f"Bearer {EXPERIMENTER_KEY}"}
    with httpx.Client(base_url=crash.system.gateway_url + "/api/v1", headers=headers,
                      timeout=30.0) as experimenter:
        study = experimenter.post("/studies", json={"name": f"durability-{uuid.uuid4().hex}"})
        assert study.status_code == 201, study.text
        factory = ParticipantFactory(crash.system, experimenter, int(study.json()["id"]))
        yield factory
        factory.close()


def _actions(steps: int) -> list[list[float]]:
    """Actions that differ step to step, so the stored arrays show they are these."""
    return [[round(math.sin(i / 5), 3), 0.3 + 0.5 * (i % 2), 0.0] for i in range(steps)]


def _drive(ws: ClientConnection, actions: list[list[float]],
           open_extra: dict[str, Any] | None = None) -> dict[str, Any]:
    ws.send(json.dumps({"type": "open", "track_seed": 0, "start": {"tile": 5, "speed": 20.0},
                        **(open_extra or {})}))
    ready = json.loads(ws.recv(timeout=30))
    assert ready["type"] == "ready", ready
    for action in actions:
        ws.send(json.dumps({"type": "action", "action": action}))
        state = json.loads(ws.recv(timeout=30))
        assert state["type"] == "state", state
    return ready


def _gateway_ws(crash: CrashSystem, token: str) -> str:
    return crash.system.gateway_url.replace("http://", "ws://") + f"/api/v1/drive?token={token}"


def _simulator_ws(crash: CrashSystem) -> str:
    return crash.system.simulator_url.replace("http://", "ws://") + "/v1/drive"


def _demos(crash: CrashSystem, participant_id: int) -> list[s.Demonstration]:
    return crash.store.list_demonstrations(participant_id)


def test_a_gateway_killed_mid_drive_loses_nothing_and_doubles_nothing(
        crash: CrashSystem, participants: ParticipantFactory) -> None:
    # The protocol's mark for a drive cut off: a client that drops while the gateway lives.
    dropped = participants("interpret")
    with connect(_gateway_ws(crash, dropped.token)) as ws:  # type: ignore[attr-defined]
        _drive(ws, _actions(20))
    began = time.perf_counter()
    reference = wait_for("the dropped client's drive", lambda: _demos(
        crash, dropped.participant_id))[0]  # type: ignore[attr-defined]
    baseline_s = time.perf_counter() - began

    driver = participants("interpret")
    pid = driver.participant_id  # type: ignore[attr-defined]
    actions = _actions(37)
    with connect(_gateway_ws(crash, driver.token)) as ws:  # type: ignore[attr-defined]
        _drive(ws, actions)
        crash.kill_gateway()
        killed = time.perf_counter()
        with pytest.raises(ConnectionClosed) as closed:
            ws.recv(timeout=30)
    assert closed.value.rcvd is None  # no close frame: the client sees 1006

    demos = wait_for("the drive in the store", lambda: _demos(crash, pid))
    rescued_s = time.perf_counter() - killed
    print(f"in the store {rescued_s:.3f} s after the gateway's SIGKILL (the simulator stored "
          f"it), {baseline_s:.3f} s after a client's drop (the gateway stored it): "
          f"ratio {rescued_s / baseline_s:.2f}")
    time.sleep(4 * INTERVAL_S + GRACE_S)  # sweeps that could double it have run
    demos = _demos(crash, pid)
    assert len(demos) == 1, demos
    stored = demos[0]
    assert stored.participant_id == pid and stored.length == 37 and stored.source == "human"
    assert (stored.interrupted, stored.used, stored.note, stored.discarded) == (
        reference.interrupted, reference.used, reference.note, reference.discarded)
    assert stored.interrupted
    back = Demonstration.from_npz(crash.store.demonstration_npz(stored.id))
    np.testing.assert_allclose(back.actions, np.asarray(actions, dtype=np.float32))
    assert back.track_seed == 0 and back.start.tile == 5
    events = [e for e in crash.store.list_events(pid) if e.kind == "drive_stopped"]
    assert [(e.detail["demonstration_id"], e.detail["stored_by"]) for e in events] == [
        (stored.id, "simulator")]
    assert crash.files() == []  # the store is the only copy

    crash.start_gateway()  # the participant comes back
    listed = driver.get("/demonstrations")
    assert listed.status_code == 200, listed.text
    assert [(d["id"], d["length"], d["interrupted"]) for d in listed.json()] == [
        (stored.id, 37, True)]


def _owner(pid: int, practice: bool = False, secret: str = STORE_TOKEN) -> dict[str, Any]:
    return {"owner": owner_claim(secret, pid, practice)}


def test_both_roads_into_the_store_make_one_demonstration(
        crash: CrashSystem, participants: ParticipantFactory) -> None:
    """A gateway that survived stores the drive; the simulator, losing its socket, stores it too:
    one row, and the simulator's files are gone."""
    pid = participants("interpret").participant_id  # type: ignore[attr-defined]
    with connect(_simulator_ws(crash)) as ws:
        _drive(ws, _actions(15), _owner(pid))
        ws.send(json.dumps({"type": "reset"}))
        saved = json.loads(ws.recv(timeout=30))
        assert saved["type"] == "saved", saved
        npz = httpx.get(f"{crash.system.simulator_url}/v1/demonstrations/"
                        f"{saved['demonstration']}").content
        first = crash.store.add_demonstration(pid, npz, drive_key=saved["demonstration"])
        # the socket closes without a stop: the simulator delivers what it holds
    wait_for("the simulator's files to go", lambda: crash.files() == [])
    assert [d.id for d in _demos(crash, pid)] == [first.id]


def test_the_sweep_stores_a_drive_whose_gateway_never_did(
        crash: CrashSystem, participants: ParticipantFactory) -> None:
    pid = participants("interpret").participant_id  # type: ignore[attr-defined]
    with connect(_simulator_ws(crash)) as ws:
        _drive(ws, _actions(12), _owner(pid))
        ws.send(json.dumps({"type": "reset"}))
        assert json.loads(ws.recv(timeout=30))["type"] == "saved"
        # the session lives on; nobody stores the saved drive: the sweep does, after the grace
        demos = wait_for("the swept drive", lambda: _demos(crash, pid))
        assert [(d.length, d.interrupted) for d in demos] == [(12, False)]
        ws.send(json.dumps({"type": "stop"}))
        assert json.loads(ws.recv(timeout=30))["type"] in ("ready", "stopped")
    wait_for("the simulator's files to go", lambda: crash.files() == [])


def test_a_released_drive_is_not_stored_by_the_simulator(
        crash: CrashSystem, participants: ParticipantFactory) -> None:
    """The gateway's DELETE is final: a practice lap or a refused drive never reaches the store."""
    pid = participants("interpret").participant_id  # type: ignore[attr-defined]
    with connect(_simulator_ws(crash)) as ws:
        _drive(ws, _actions(8), _owner(pid))
        ws.send(json.dumps({"type": "reset"}))
        saved = json.loads(ws.recv(timeout=30))
        url = f"{crash.system.simulator_url}/v1/demonstrations/{saved['demonstration']}"
        assert httpx.delete(url).status_code == 204
        assert httpx.delete(url).status_code == 404
        assert httpx.get(url).status_code == 404
    time.sleep(4 * INTERVAL_S + GRACE_S)
    assert _demos(crash, pid) == [] and crash.files() == []


def test_practice_drives_are_dropped_not_stored(crash: CrashSystem,
                                                participants: ParticipantFactory) -> None:
    pid = participants("interpret").participant_id  # type: ignore[attr-defined]
    with connect(_simulator_ws(crash)) as ws:
        _drive(ws, _actions(10), _owner(pid, practice=True))
    wait_for("the simulator's files to go", lambda: crash.files() == [])
    assert _demos(crash, pid) == []


@pytest.mark.parametrize("owner", [
    {"owner": owner_claim("not-the-store-token", 1, False)},
    {"owner": {"participant_id": 1, "practice": False}},
    {"owner": {**owner_claim(STORE_TOKEN, 1, False), "participant_id": 2}},
    {"owner": "participant 1"},
])
def test_an_owner_claim_the_gateway_did_not_sign_is_refused(crash: CrashSystem,
                                                            owner: dict[str, Any]) -> None:
    with connect(_simulator_ws(crash)) as ws:
        ws.send(json.dumps({"type": "open", "track_seed": 0, **owner}))
        refused = json.loads(ws.recv(timeout=30))
        assert (refused["type"], refused["code"], refused["field"]) == ("error", "bad_owner",
                                                                         "owner")
        ws.send(json.dumps({"type": "open", "track_seed": 0}))  # the session goes on
        assert json.loads(ws.recv(timeout=30))["type"] == "ready"


def test_a_drive_waits_for_a_store_that_was_down(crash: CrashSystem,
                                                 participants: ParticipantFactory) -> None:
    """Store and gateway both gone when the drive is cut off: the simulator keeps the drive
    and stores it once the store answers again (last: it restarts the store)."""
    pid = participants("interpret").participant_id  # type: ignore[attr-defined]
    crash.store_process.stop()
    try:
        with connect(_simulator_ws(crash)) as ws:
            _drive(ws, _actions(9), _owner(pid))
        time.sleep(4 * INTERVAL_S + GRACE_S)  # deliveries tried and failed meanwhile
        held = crash.files()
        assert len(held) == 2 and sum(name.endswith(".owner.json") for name in held) == 1, held
    finally:
        crash.store_process.start()
    demos = wait_for("the drive once the store is back", lambda: _demos(crash, pid))
    assert [(d.length, d.interrupted) for d in demos] == [(9, True)]
    wait_for("the simulator's files to go", lambda: crash.files() == [])


def test_a_drive_the_gateway_could_not_store_is_stored_by_the_simulator_later(
        crash: CrashSystem, participants: ParticipantFactory) -> None:
    """The gateway lives but the store is down when the participant's connection drops: the
    gateway keeps its hands off the simulator's copy, and the sweep stores it, cut off, once the
    store is back (it restarts the store)."""
    driver = participants("interpret")
    pid = driver.participant_id  # type: ignore[attr-defined]
    with connect(_gateway_ws(crash, driver.token)) as ws:  # type: ignore[attr-defined]
        _drive(ws, _actions(11))
        crash.store_process.stop()
    try:
        # The gateway stops the session for the dropped client and fails to store the drive.
        wait_for("the simulator holding the drive",
                 lambda: any(name.endswith(".owner.json") for name in crash.files()))
        time.sleep(4 * INTERVAL_S + GRACE_S)
        assert len(crash.files()) == 2, crash.files()  # still held: nobody released it
    finally:
        crash.store_process.start()
    demos = wait_for("the drive once the store is back", lambda: _demos(crash, pid))
    assert [(d.length, d.interrupted) for d in demos] == [(11, True)]
    wait_for("the simulator's files to go", lambda: crash.files() == [])


@pytest.mark.parametrize(("frame", "practice"), [
    ({"type": "open"}, False),
    ({"type": "open", "track_seed": 0, "owner": owner_claim(STORE_TOKEN, 999, False)}, False),
    ({"type": "open", "track_seed": 1234, "owner": {"participant_id": 999}}, True),
])
def test_the_gateway_signs_every_open_and_replaces_a_clients_claim(frame: dict[str, Any],
                                                                   practice: bool) -> None:
    from interpretrt.gateway.drive_messages import rewrite_open
    from interpretrt.gateway.settings import GatewaySettings

    def owner(is_practice: bool) -> dict[str, Any]:
        return owner_claim(STORE_TOKEN, 7, is_practice)

    forward, refusal = rewrite_open(json.dumps(frame), GatewaySettings(track_seed=0), owner)
    assert refusal is None and forward is not None
    assert json.loads(forward)["owner"] == owner_claim(STORE_TOKEN, 7, practice)
