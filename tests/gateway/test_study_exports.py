"""A protocol study run through the REST API, then everything the experimenter reads of it: the
live overview, one participant's detail with the replays, every export table as CSV and Parquet,
the analysis input (analysis.zip, read by the analysis package itself) and the HTML report.

Real store, gateway and worker processes; participants consent, answer the surveys, teach, train
(two trials for one of them), submit a trial that is not their newest, get evaluated (the bonus
and the quick suite), answer the questionnaire and finish or withdraw. A second study with the
practice gate gets its practice laps the way the drive relay records them (the store client).
"""

from __future__ import annotations

import csv
import io
import time
import uuid
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pyarrow.parquet as pq
import pytest

from interpretrt.demonstration import Demonstration
from interpretrt.store_api.client import StoreClient
from tests.gateway.conftest import STORE_TOKEN, ParticipantFactory, System
from tests.gateway.payloads import valid_npz
from tests.support.services import Service

pytestmark = [pytest.mark.slow, pytest.mark.timeout(900)]

OCTET = {"Content-Type": "application/octet-stream"}
TABLES = ("participants", "instructions", "demonstrations", "history", "evaluations", "events",
          "surveys", "practice_attempts", "submissions", "stages")
BACKGROUND = {"age": 34, "gender": "woman", "ai_experience": "some", "driving_games": "rarely"}
#: Odd SUS items 4 and even ones 2: each item scores 3, so the 0-40 sum is 30.
SUS = {f"sus_{n}": 4 if n % 2 else 2 for n in range(1, 11)}
PROTOCOL = {"practice": {"required": False}, "evaluation_profile": "quick",
            "bonus": {"starts": 1}}
#: The quick suite's runs per condition (the bonus drives are not part of it).
QUICK_RUNS = {"nominal": 1, "unseen": 4, "edge": 3, "noise_low": 1, "noise_high": 1}


def _wait(client: httpx.Client, path: str, timeout_s: float = 300.0) -> dict[str, Any]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = client.get(path).json()
        if job["state"] in ("succeeded", "failed"):
            assert job["state"] == "succeeded", job
            return job
        time.sleep(0.5)
    raise AssertionError(f"{path} did not finish in {timeout_s} s")


def _ok(response: httpx.Response, status: int = 200) -> Any:
    assert response.status_code == status, response.text
    return response.json()


def _start(client: httpx.Client) -> None:
    """Consent and the background survey: the participant is teaching after them."""
    assert _ok(client.post("/consent", json={"agree": True}))["stage"] == "background"
    _ok(client.post("/surveys/background", json={"answers": BACKGROUND}), 201)
    assert _ok(client.get("/protocol"))["stage"] == "teaching"


def _train(client: httpx.Client) -> dict[str, Any]:
    job = _ok(client.post("/train-and-test"), 202)
    return _wait(client, f"/jobs/{job['id']}")


def _questionnaire(client: httpx.Client, seen: int, unseen: int) -> None:
    answers = {**SUS, "perception_seen": seen, "perception_unseen": unseen,
               "feedback": "=SUM(A1:A9) it was fun"}
    _ok(client.post("/surveys/post_study", json={"answers": answers}), 201)


@pytest.fixture(scope="module")
def study(system: System, experimenter: httpx.Client, workers: Service) -> Iterator[dict]:
    """A: two trials, submits the first, finishes. B (baseline): one trial, submits, answers,
    then withdraws. C: taught, never trained. D: enrolled only, with a formula for a label."""
    created = _ok(experimenter.post("/studies", json={
        "name": f"exports-{uuid.uuid4().hex[:8]}", "min_tests": 0, "protocol": PROTOCOL}), 201)
    factory = ParticipantFactory(system, experimenter, created["id"])
    a, b, c = factory("interpret"), factory("baseline"), factory("interpret")
    d = _ok(experimenter.post(f"/studies/{created['id']}/participants", json={
        "condition": "baseline", "label": "=HYPERLINK(\"http://x\")"}), 201)
    for client in (a, b, c):
        _start(client)
    _ok(a.post("/instructions", json={"text": "slow down before sharp turns"}), 201)
    demos = {key: _ok(client.post("/demonstrations", content=valid_npz(steps, seed),
                                  headers=OCTET), 201)
             for key, client, steps, seed in (("a1", a, 80, 1), ("a2", a, 70, 2),
                                              ("b1", b, 90, 3), ("c1", c, 60, 4))}
    _train(a)
    _train(b)
    demos["a3"] = _ok(a.post("/demonstrations", content=valid_npz(100, 5), headers=OCTET), 201)
    _train(a)
    history = {"a": _ok(a.get("/history")), "b": _ok(b.get("/history"))}
    assert len(history["a"]) == 2 and len(history["b"]) == 1
    submitted = _ok(a.post("/submit", json={"history_entry_id": history["a"][0]["id"]}))
    assert submitted["trial"] == 1, submitted
    _ok(b.post("/submit", json={}))
    for client in (a, b):
        job_id = _ok(client.get("/submission"))["evaluation_job_id"]
        _wait(experimenter, f"/admin/jobs/{job_id}")
    _questionnaire(a, seen=5, unseen=3)
    _questionnaire(b, seen=2, unseen=1)
    assert _ok(a.post("/finish"))["stage"] == "done"
    assert _ok(b.post("/withdraw", json={"reason": "had to leave"}))["stage"] == "withdrawn"
    yield {"study": created, "a": a, "b": b, "c": c, "d": d, "demos": demos, "history": history}
    factory.close()


def _rows(study: dict, key: str) -> dict[str, Any]:
    return {"a": study["a"].participant_id, "b": study["b"].participant_id,
            "c": study["c"].participant_id, "d": study["d"]["id"]}[key]


# --- who may read, and what is refused ------------------------------------------------------


def test_new_routes_are_the_experimenters(system: System, experimenter: httpx.Client,
                                          participants: ParticipantFactory,
                                          study_id: int) -> None:
    someone = participants("interpret")
    pid = someone.participant_id
    paths = [f"/admin/studies/{study_id}/export/events.parquet",
             f"/admin/studies/{study_id}/export/surveys.csv",
             f"/admin/studies/{study_id}/export/analysis.zip",
             f"/admin/participants/{pid}/detail"]
    for path in paths:
        assert someone.get(path).status_code == 403, path
        assert httpx.get(system.gateway_url + "/api/v1" + path).status_code == 401, path
        assert experimenter.get(path).status_code == 200, path
    for path in ("/admin/studies/999999/export/stages.parquet",
                 "/admin/studies/999999/export/analysis.zip", "/admin/studies/999999/report.html",
                 "/admin/participants/999999/detail", "/admin/demonstrations/999999/npz",
                 "/admin/rollouts/999999/trajectory"):
        response = experimenter.get(path)
        assert response.status_code == 404, (path, response.text)
        assert response.json()["error"]["code"] == "not_found"
    assert experimenter.get(f"/admin/studies/{study_id}/export/policies.parquet"
                            ).status_code == 422


# --- the live view and one participant ------------------------------------------------------


def test_overview_shows_stages_and_the_submitted_trial(experimenter: httpx.Client,
                                                       study: dict) -> None:
    body = _ok(experimenter.get(f"/admin/studies/{study['study']['id']}/overview"))
    assert body["has_protocol"] is True
    rows = {row["id"]: row for row in body["participants"]}
    a, b = rows[_rows(study, "a")], rows[_rows(study, "b")]
    c, d = rows[_rows(study, "c")], rows[_rows(study, "d")]
    first, second = study["history"]["a"]
    assert (a["stage"], a["withdrawn"], a["trained"], a["trials"]) == ("done", False, True, 2)
    assert a["surveys"] == ["background", "post_study"] and a["practice"]["required"] is False
    # The submitted trial is trial 1, not the newer trial 2 the live score shows.
    assert a["submission"]["trial"] == 1 and a["submission"]["policy_id"] == first["policy_id"]
    assert a["submission"]["nominal_eas"] == pytest.approx(first["nominal_eas"])
    assert a["last_nominal_eas"] == pytest.approx(second["nominal_eas"])
    assert a["submission"]["bonus"] is not None and a["submission"]["base_payment"] == 15.0
    assert 0.0 <= a["submission"]["bonus"] <= 5.0
    assert (b["stage"], b["withdrawn"]) == ("withdrawn", True) and b["withdrawn_at"]
    assert (c["stage"], c["trained"], c["taught"], c["submission"]) == ("teaching", False, True,
                                                                         None)
    assert (d["stage"], d["joined"], d["last_activity_at"]) == ("consent", False, None)
    assert a["stage_entered_at"] >= a["submission"]["submitted_at"]


def test_participant_detail_holds_the_whole_record(experimenter: httpx.Client,
                                                   study: dict) -> None:
    first, second = study["history"]["a"]
    detail = _ok(experimenter.get(f"/admin/participants/{_rows(study, 'a')}/detail"))
    assert detail["stage"] == "done" and detail["has_protocol"] is True
    assert [v["stage"] for v in detail["stages"]] == [
        "consent", "background", "teaching", "questionnaire", "debrief", "done"]
    assert detail["stages"][-1]["left_at"] is None and detail["stages"][0]["seconds"] >= 0
    assert [i["text"] for i in detail["instructions"]] == ["slow down before sharp turns"]
    strategy = detail["strategy"]
    assert strategy["current"]["policy_id"] == second["policy_id"]
    assert strategy["submitted"]["policy_id"] == first["policy_id"]
    assert strategy["submitted"]["trial"] == 1 and strategy["submitted"]["summary"]
    assert strategy["submitted"]["instructions"] == ["slow down before sharp turns"]
    assert sorted(strategy["submitted"]["demonstration_ids"]) == sorted(
        study["demos"][k]["id"] for k in ("a1", "a2"))
    assert [(t["trial"], t["submitted"]) for t in detail["history"]] == [(1, True), (2, False)]
    kinds = [e["kind"] for e in detail["events"]]
    for kind in ("consent", "survey", "submit", "stage", "evaluated"):
        assert kind in kinds, kinds
    forms = {s["form"]: s for s in detail["surveys"]}
    assert forms["post_study"]["scores"]["sus_sum"] == 30.0
    answers = {x["question_id"]: x for x in forms["background"]["answers"]}
    assert answers["age"]["answer"] == 34 and answers["age"]["question"] == "How old are you?"
    assert detail["submission"]["trial"] == 1 and detail["submission"]["bonus"] is not None
    assert detail["practice_attempts"] == []
    demo = next(d for d in detail["demonstrations"] if d["id"] == study["demos"]["a1"]["id"])
    replay = experimenter.get(demo["replay_url"].removeprefix("/api/v1"))
    assert replay.status_code == 200
    assert len(Demonstration.from_npz(replay.content)) == 80
    trajectory = experimenter.get(detail["history"][0]["replay_url"].removeprefix("/api/v1"))
    assert trajectory.status_code == 200 and trajectory.content[:2] == b"PK"
    baseline = _ok(experimenter.get(f"/admin/participants/{_rows(study, 'b')}/detail"))
    assert baseline["instructions"] is None and baseline["stage"] == "withdrawn"
    assert baseline["strategy"]["submitted"]["kind"] == "mlp"


# --- the export tables ----------------------------------------------------------------------


def _export(experimenter: httpx.Client, study_id: int,
            table: str) -> tuple[list[dict[str, str]], list[dict[str, Any]]]:
    """The table as CSV rows (text) and as Parquet rows (typed), checked to agree in shape."""
    text = experimenter.get(f"/admin/studies/{study_id}/export/{table}.csv")
    assert text.status_code == 200, text.text
    assert f"study-{study_id}-{table}.csv" in text.headers["content-disposition"]
    reader = csv.DictReader(io.StringIO(text.text))
    rows = list(reader)
    binary = experimenter.get(f"/admin/studies/{study_id}/export/{table}.parquet")
    assert binary.status_code == 200, binary.text
    assert binary.headers["content-type"] == "application/vnd.apache.parquet"
    parquet = pq.read_table(io.BytesIO(binary.content))
    assert parquet.column_names == reader.fieldnames, table
    assert parquet.num_rows == len(rows), table
    return rows, parquet.to_pylist()


def test_every_table_parses_in_both_formats(experimenter: httpx.Client, study: dict) -> None:
    for table in TABLES:
        _export(experimenter, study["study"]["id"], table)


def test_participants_and_submissions(experimenter: httpx.Client, study: dict) -> None:
    sid = study["study"]["id"]
    people, typed = _export(experimenter, sid, "participants")
    assert [int(p["id"]) for p in people] == [_rows(study, k) for k in "abcd"]
    assert [p["stage"] for p in people] == ["done", "withdrawn", "teaching", "consent"]
    # A formula in a label is neutralised in the CSV, kept as typed in Parquet.
    assert people[3]["label"] == "'=HYPERLINK(\"http://x\")"
    assert typed[3]["label"] == "=HYPERLINK(\"http://x\")"
    assert typed[1]["withdrawn_at"] is not None and typed[0]["withdrawn_at"] is None
    rows, typed = _export(experimenter, sid, "submissions")
    by_pid = {row["participant_id"]: row for row in typed}
    a = by_pid[_rows(study, "a")]
    assert a["trial"] == 1 and a["policy_id"] == study["history"]["a"][0]["policy_id"]
    assert a["base_payment"] == 15.0 and a["total_payment"] == pytest.approx(15.0 + a["bonus"])
    assert by_pid[_rows(study, "b")]["withdrawn_at"] is not None


def test_history_demonstrations_and_instructions(experimenter: httpx.Client,
                                                 study: dict) -> None:
    sid = study["study"]["id"]
    _, history = _export(experimenter, sid, "history")
    mine = [h for h in history if h["participant_id"] == _rows(study, "a")]
    assert [(h["trial"], h["submitted"]) for h in mine] == [(1, True), (2, False)]
    _, demos = _export(experimenter, sid, "demonstrations")
    assert sorted(d["length"] for d in demos) == [60, 70, 80, 90, 100]
    assert all(d["discarded"] is False and d["interrupted"] is False for d in demos)
    _, instructions = _export(experimenter, sid, "instructions")
    assert [i["text"] for i in instructions] == ["slow down before sharp turns"]


def test_surveys_one_row_per_answer_and_score(experimenter: httpx.Client, study: dict) -> None:
    rows, typed = _export(experimenter, study["study"]["id"], "surveys")
    a = [r for r in typed if r["participant_id"] == _rows(study, "a")]
    answers = {(r["form"], r["question_id"]): r for r in a if r["entry"] == "answer"}
    assert answers[("background", "gender")]["answer"] == "woman"
    assert answers[("background", "age")]["answer_number"] == 34.0
    assert answers[("post_study", "sus_1")]["question"].startswith("I think that I would like")
    assert answers[("post_study", "perception_seen")]["answer_number"] == 5.0
    assert len([k for k in answers if k[0] == "post_study"]) == 13  # 10 SUS, 2 perception, text
    scores = {r["question_id"]: r["answer_number"] for r in a if r["entry"] == "score"}
    assert scores == {"sus_sum": 30.0, "sus_score": 75.0}
    feedback = next(r for r in rows if r["question_id"] == "feedback"
                    and r["participant_id"] == str(_rows(study, "a")))
    assert feedback["answer"].startswith("'=SUM")  # free text is spreadsheet-safe too


def test_events_stages_and_evaluations(experimenter: httpx.Client, study: dict) -> None:
    sid = study["study"]["id"]
    a_id = _rows(study, "a")
    _, events = _export(experimenter, sid, "events")
    submit = next(e for e in events if e["participant_id"] == a_id and e["kind"] == "submit")
    assert '"trial":1' in submit["detail"]
    _, stages = _export(experimenter, sid, "stages")
    visits = [s for s in stages if s["participant_id"] == a_id]
    assert [s["stage"] for s in visits][-3:] == ["questionnaire", "debrief", "done"]
    assert [s["visit"] for s in visits] == list(range(1, len(visits) + 1))
    assert all(s["seconds"] >= 0 for s in visits[:-1]) and visits[-1]["left_at"] is None
    _, runs = _export(experimenter, sid, "evaluations")
    mine = [r for r in runs if r["participant_id"] == a_id]
    assert {r["policy_id"] for r in mine} == {study["history"]["a"][0]["policy_id"]}
    assert all(r["submitted"] for r in mine)
    counted: dict[str, int] = {}
    for run in mine:
        counted[run["suite_condition"]] = counted.get(run["suite_condition"], 0) + 1
    assert counted == QUICK_RUNS
    assert all(r["eas"] is not None and r["steps"] > 0 for r in mine)


def test_practice_attempts_as_the_drive_relay_records_them(system: System,
                                                           experimenter: httpx.Client) -> None:
    created = _ok(experimenter.post("/studies", json={
        "name": f"practice-{uuid.uuid4().hex[:8]}", "protocol": {}}), 201)
    factory = ParticipantFactory(system, experimenter, created["id"])
    try:
        client = factory("interpret")
        _ok(client.post("/consent", json={"agree": True}))
        _ok(client.post("/surveys/background", json={"answers": BACKGROUND}), 201)
        with StoreClient(system.env["INTERPRET_STORE_URL"], STORE_TOKEN) as store:
            for progress, speed in ((0.5, 30.0), (0.95, 45.0), (0.92, 50.0), (1.0, 43.0)):
                store.add_practice_attempt(client.participant_id, track_seed=1234,
                                           progress=progress, average_speed=speed, steps=900)
        _, attempts = _export(experimenter, created["id"], "practice_attempts")
        assert [(a["attempt"], a["passed"]) for a in attempts] == [
            (1, False), (2, True), (3, True), (4, True)]
        _, stages = _export(experimenter, created["id"], "stages")
        assert stages[-1]["stage"] == "teaching" and stages[-1]["reason"] == "passed"
        detail = _ok(experimenter.get(f"/admin/participants/{client.participant_id}/detail"))
        assert len(detail["practice_attempts"]) == 4 and detail["practice"]["done"]
    finally:
        factory.close()


# --- the analysis input and the report ------------------------------------------------------


def _zip_csvs(content: bytes) -> dict[str, list[dict[str, str]]]:
    archive = zipfile.ZipFile(io.BytesIO(content))
    return {name: list(csv.DictReader(io.StringIO(archive.read(name).decode())))
            for name in archive.namelist()}


def test_analysis_zip_matches_the_contract(experimenter: httpx.Client, study: dict,
                                           tmp_path: Path) -> None:
    response = experimenter.get(f"/admin/studies/{study['study']['id']}/export/analysis.zip")
    assert response.status_code == 200, response.text
    archive = zipfile.ZipFile(io.BytesIO(response.content))
    assert sorted(archive.namelist()) == ["evaluation_runs.csv", "participants.csv",
                                          "trials.csv"]
    header = {name: archive.read(name).decode().splitlines()[0] for name in archive.namelist()}
    assert header == {
        "participants.csv": "participant_id,condition,status,nominal_eas,demo_steps,sus_sum,"
                            "perception_seen,perception_unseen,completion_minutes,bonus",
        "evaluation_runs.csv": "participant_id,condition,suite_condition,track_seed,run_index,eas",
        "trials.csv": "participant_id,condition,trial_index,nominal_eas"}
    tables = _zip_csvs(response.content)
    people = {int(p["participant_id"]): p for p in tables["participants.csv"]}
    first, second = study["history"]["a"]
    a = people[_rows(study, "a")]
    assert (a["condition"], a["status"]) == ("interpret", "complete")
    assert float(a["nominal_eas"]) == pytest.approx(first["nominal_eas"])
    assert int(a["demo_steps"]) == 80 + 70  # trial 1's demonstrations, not trial 2's three
    assert (float(a["sus_sum"]), a["perception_seen"], a["perception_unseen"]) == (30.0, "5", "3")
    assert float(a["completion_minutes"]) > 0 and float(a["bonus"]) >= 0
    b = people[_rows(study, "b")]
    assert (b["condition"], b["status"]) == ("baseline", "withdrawn")
    assert float(b["completion_minutes"]) > 0  # to the questionnaire: B never reached `done`
    assert int(b["demo_steps"]) == 90 and b["sus_sum"] == "30.0"
    for key in "cd":
        row = people[_rows(study, key)]
        assert row["status"] == "incomplete"
        assert all(row[k] == "" for k in ("nominal_eas", "demo_steps", "sus_sum", "bonus"))
    runs = tables["evaluation_runs.csv"]
    assert {int(r["participant_id"]) for r in runs} == {_rows(study, "a"), _rows(study, "b")}
    assert {r["suite_condition"] for r in runs} == set(QUICK_RUNS)
    assert len(runs) == 2 * sum(QUICK_RUNS.values())
    trials = [(int(t["participant_id"]), int(t["trial_index"]), float(t["nominal_eas"]))
              for t in tables["trials.csv"]]
    assert trials[:2] == [(_rows(study, "a"), 1, pytest.approx(first["nominal_eas"])),
                          (_rows(study, "a"), 2, pytest.approx(second["nominal_eas"]))]
    # The analysis package reads it as it is.
    from interpretrt.analysis import load_study_data

    (tmp_path / "analysis.zip").write_bytes(response.content)
    data = load_study_data(tmp_path / "analysis.zip")
    assert len(data.participants) == 4 and len(data.trials) == 3
    assert set(data.evaluation_runs["suite_condition"]) == set(QUICK_RUNS)


def test_report_is_the_analysis_html(experimenter: httpx.Client, study: dict) -> None:
    response = experimenter.get(f"/admin/studies/{study['study']['id']}/report.html",
                                timeout=300.0)
    assert response.status_code == 200, response.text
    assert response.headers["content-type"].startswith("text/html")
    page = response.text
    assert page.startswith("<!DOCTYPE html>") and study["study"]["name"] in page
    assert "H1" in page and "H6" in page
    # The same data again: the report kept from the first request, at once and the same.
    began = time.monotonic()
    again = experimenter.get(f"/admin/studies/{study['study']['id']}/report.html",
                             timeout=300.0)
    print(f"report again in {time.monotonic() - began:.3f} s")
    assert again.status_code == 200 and again.text == page
