"""The study protocol through the public REST API and the live drive, with real processes: a
participant goes from consent to done; the practice gate counts laps the server measured; the
submission names the chosen trial, ends teaching and earns a bonus from a real evaluation."""

from __future__ import annotations

import json
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from websockets.sync.client import connect

from tests.gateway.conftest import EXPERIMENTER_KEY, ParticipantFactory, System
from tests.gateway.payloads import valid_npz
from tests.support.services import Service

pytestmark = pytest.mark.slow

BACKGROUND = {"age": 27, "gender": "man", "ai_experience": "some", "driving_games": "often"}
POST_STUDY = {**{f"sus_{n}": 4 if n % 2 else 2 for n in range(1, 11)},
              "perception_seen": 5, "perception_unseen": 3, "feedback": "fun <b>really</b>"}


@pytest.fixture(scope="module")
def protocol_participants(system: System, experimenter: httpx.Client) -> Iterator[
        ParticipantFactory]:
    study = experimenter.post("/studies", json={
        "name": f"protocol-{uuid.uuid4().hex[:8]}", "min_tests": 1,
        "protocol": {"practice": {"passes_in_row": 1, "pass_progress": 0.001, "pass_speed": 0},
                     "min_demonstration_steps": 30, "evaluation_profile": "quick",
                     "bonus": {"starts": 2}}})
    assert study.status_code == 201, study.text
    assert study.json()["protocol"]["practice"]["passes_in_row"] == 1
    factory = ParticipantFactory(system, experimenter, study.json()["id"])
    yield factory
    for client in factory.clients:
        client.close()


def _drive(system: System, token: str, steps: int, **open_fields: Any) -> dict[str, Any]:
    """Open a live drive, send `steps` actions, stop; the `stopped` reply."""
    url = system.gateway_url.replace("http://", "ws://") + f"/api/v1/drive?token={token}"
    with connect(url) as ws:
        ws.send(json.dumps({"type": "open", **open_fields}))
        ready = json.loads(ws.recv(timeout=60))
        assert ready["type"] == "ready", ready
        for _ in range(steps):
            ws.send(json.dumps({"type": "action", "action": [0.0, 0.6, 0.0]}))
            assert json.loads(ws.recv(timeout=30))["type"] == "state"
        ws.send(json.dumps({"type": "stop"}))
        while True:
            reply = json.loads(ws.recv(timeout=60))
            if reply["type"] == "stopped":
                return reply


def _wait(client: httpx.Client, path: str, done: Any, what: str, timeout: float = 600) -> Any:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        body = client.get(path).json()
        if done(body):
            return body
        time.sleep(1.0)
    raise AssertionError(f"gave up waiting for {what} after {timeout} s: {body}")


def test_a_participant_goes_from_consent_to_done(system: System, simulator: str,
                                                 workers: Service,
                                                 protocol_participants: ParticipantFactory
                                                 ) -> None:
    client = protocol_participants("interpret")
    token = client.token  # type: ignore[attr-defined]
    status = client.get("/protocol").json()
    assert status["stage"] == "consent" and status["has_protocol"]
    assert "voluntary" in status["settings"]["consent_text"]
    early = client.post("/instructions", json={"text": "slow down before turns"})
    assert early.status_code == 409 and early.json()["error"]["code"] == "wrong_stage"

    assert client.post("/consent", json={"agree": True}).json()["stage"] == "background"
    wrong = client.post("/surveys/background", json={"answers": {**BACKGROUND, "age": 7}})
    assert wrong.status_code == 422 and wrong.json()["error"]["details"] == {"field": "age"}
    assert client.post("/surveys/background", json={"answers": BACKGROUND}).status_code == 201

    practice = client.get("/practice").json()
    assert practice["attempts"] == 0 and not practice["done"]
    assert practice["next_track_seed"] != 0
    stopped = _drive(system, token, 40, track_seed=practice["next_track_seed"])
    assert stopped["stored_demonstration"] is None  # practice drives are never demonstrations
    assert "store_error" not in stopped  # ... and a counted attempt is no error
    assert stopped["practice"]["attempts"] == 1 and stopped["practice"]["done"], stopped
    assert client.get("/me").json()["stage"] == "teaching"

    # A drive shorter than the study's minimum is kept as not used, and says why.
    short = _drive(system, token, 10)["stored_demonstration"]
    assert short["used"] is False and "10 steps" in short["note"]
    assert client.post(f"/demonstrations/{short['id']}/discard").status_code == 200
    assert [d["id"] for d in client.get("/demonstrations").json()] == []
    for seed in (1, 2):
        assert client.post("/demonstrations", content=valid_npz(80, seed)).status_code == 201
    assert client.post("/instructions", json={"text": "stay in the middle"}).status_code == 201
    for _ in range(2):
        job = client.post("/train-and-test")
        assert job.status_code == 202, job.text
        _wait(client, f"/jobs/{job.json()['id']}", lambda body: body["state"] in (
            "succeeded", "failed"), "the train-and-test")
    history = client.get("/history").json()
    assert len(history) == 2

    submitted = client.post("/submit", json={"history_entry_id": history[0]["id"]})
    assert submitted.status_code == 200, submitted.text
    body = submitted.json()
    assert body["trial"] == 1 and body["stage"] == "questionnaire"
    assert body["label"] == f"Trial 1, average speed {history[0]['nominal_eas']:.1f}"
    refused = client.post("/train-and-test")
    assert refused.status_code == 409 and refused.json()["error"]["code"] == "teaching_closed"
    other = client.post("/submit", json={"history_entry_id": history[1]["id"]})
    assert other.status_code == 409 and other.json()["error"]["code"] == "already_submitted"

    evaluated = _wait(client, "/submission", lambda sub: sub["bonus"] is not None,
                      "the submission's bonus evaluation")
    assert evaluated["trial"] == 1 and evaluated["base_payment"] == 15.0
    assert 0.0 <= evaluated["bonus"] <= 5.0 and evaluated["bonus_eas"] >= 0.0

    answered = client.post("/surveys/post_study", json={"answers": POST_STUDY})
    assert answered.status_code == 201, answered.text
    assert answered.json()["scores"] == {"sus_sum": 30.0, "sus_score": 75.0}
    assert client.post("/finish").json()["stage"] == "done"
    final = client.get("/protocol").json()
    assert [visit["stage"] for visit in final["stages"]] == [
        "consent", "background", "practice", "teaching", "questionnaire", "debrief", "done"]
    events = protocol_participants.experimenter.get(
        f"/admin/participants/{client.participant_id}/detail")  # type: ignore[attr-defined]
    if events.status_code == 200:  # the experimenter's view of the same log
        kinds = {event["kind"] for event in events.json().get("events", [])}
        assert {"drive_started", "drive_stopped", "practice_attempt", "submit"} <= kinds


def test_declining_consent_closes_everything(protocol_participants: ParticipantFactory) -> None:
    client = protocol_participants("baseline")
    status = client.post("/consent", json={"agree": False}).json()
    assert status["stage"] == "withdrawn" and status["withdrawn_at"]
    for method, path, payload in (("POST", "/surveys/background", {"answers": BACKGROUND}),
                                  ("POST", "/train-and-test", None),
                                  ("POST", "/finish", None)):
        assert client.request(method, path, json=payload).status_code == 409, path


def test_interpret_analyze_reads_the_study_from_the_gateway(
        system: System, protocol_participants: ParticipantFactory, tmp_path: Path) -> None:
    # Runs after the participants above: one done (interpret), one withdrawn (baseline).
    def analyze(study: int) -> subprocess.CompletedProcess[str]:
        return subprocess.run([str(Path(sys.executable).with_name("interpret")), "analyze",
                               str(study), "--gateway-url", system.gateway_url, "--key",
                               EXPERIMENTER_KEY, "--out", str(tmp_path / "report"), "--json"],
                              capture_output=True, text=True, timeout=300)

    done = analyze(protocol_participants.study_id)
    assert done.returncode == 0, done.stdout + done.stderr
    assert done.stdout.count("\n") == 1, done.stdout  # one JSON object, nothing else
    result = json.loads(done.stdout)
    assert {"participants", "excluded", "hypotheses", "report"} <= set(result)
    assert Path(result["report"]).is_file()
    withdrawn = [row for row in result["excluded"] if "withdr" in row["reason"]]
    assert [row["condition"] for row in withdrawn] == ["baseline"]
    assert set(result["hypotheses"]) == {"H1", "H2", "H3", "H4", "H5", "H6"}
    missing = analyze(999999)
    assert missing.returncode == 1, missing.stdout + missing.stderr
    assert "999999" in json.loads(missing.stdout)["error"], missing.stdout


def test_a_drive_cut_off_is_kept_as_not_used_and_says_so(
        system: System, simulator: str, protocol_participants: ParticipantFactory) -> None:
    client = protocol_participants("baseline")
    token = client.token  # type: ignore[attr-defined]
    client.post("/consent", json={"agree": True})
    client.post("/surveys/background", json={"answers": BACKGROUND})
    _drive(system, token, 40, track_seed=client.get("/practice").json()["next_track_seed"])
    assert client.get("/me").json()["stage"] == "teaching"
    url = system.gateway_url.replace("http://", "ws://") + f"/api/v1/drive?token={token}"
    with connect(url) as ws:  # 60 steps, then the connection drops without a stop
        ws.send(json.dumps({"type": "open"}))
        assert json.loads(ws.recv(timeout=60))["type"] == "ready"
        for _ in range(60):
            ws.send(json.dumps({"type": "action", "action": [0.1, 0.5, 0.0]}))
            ws.recv(timeout=30)
    kept = _wait(client, "/demonstrations", lambda demos: len(demos) == 1,
                 "the cut-off drive to be stored", timeout=60)[0]
    assert kept["interrupted"] is True and kept["used"] is False and kept["length"] == 60
    assert "cut off" in kept["note"]
    moved = client.patch(f"/demonstrations/{kept['id']}", json={"used": True})
    assert moved.status_code == 200 and moved.json()["used"] is True  # the person may keep it
