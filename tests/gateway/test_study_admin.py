"""The experimenter's study overview, job queue and exports, through the real gateway and store:
who may call them, what the overview counts, and that the exports hold what was uploaded."""

from __future__ import annotations

import csv
import io
import json
import uuid
import zipfile
from collections.abc import Iterator
from pathlib import Path

import httpx
import numpy as np
import pyarrow as pa
import pytest

from tests.gateway.conftest import ParticipantFactory, System
from tests.support.factories import demonstration

OCTET = {"Content-Type": "application/octet-stream"}


@pytest.fixture(scope="module")
def filled_study(system: System, experimenter: httpx.Client) -> Iterator[dict]:
    """A study of its own: an interpret participant with instructions and two demonstrations
    (one set aside), a baseline participant with one, and one who never joined."""
    study = experimenter.post("/studies", json={"name": f"admin-{uuid.uuid4().hex[:8]}",
                                                "min_tests": 3}).json()
    factory = ParticipantFactory(system, experimenter, study["id"])
    teacher, baseline = factory("interpret"), factory("baseline")
    absent = experimenter.post(f"/studies/{study['id']}/participants",
                               json={"condition": "baseline", "label": "absent"}).json()
    demos = {"a": demonstration(30, seed=1), "b": demonstration(12, seed=2),
             "c": demonstration(20, seed=3)}
    ids = {}
    for key, client in (("a", teacher), ("b", teacher), ("c", baseline)):
        response = client.post("/demonstrations", content=demos[key].to_npz(), headers=OCTET)
        assert response.status_code == 201, response.text
        ids[key] = response.json()["id"]
    assert teacher.patch(f"/demonstrations/{ids['b']}", json={"used": False}).status_code == 200
    for text in ("slow down before sharp turns", "stay near the centre"):
        assert teacher.post("/instructions", json={"text": text}).status_code == 201
    first = teacher.get("/instructions").json()[0]["id"]
    assert teacher.delete(f"/instructions/{first}").status_code in (200, 204)
    yield {"study": study, "teacher": teacher, "baseline": baseline, "absent": absent,
           "demos": demos, "ids": ids}
    factory.close()


def test_experimenter_only(experimenter: httpx.Client, participants: ParticipantFactory,
                           system: System, study_id: int) -> None:
    participant = participants("interpret")
    paths = [f"/admin/studies/{study_id}/overview", "/admin/jobs",
             f"/admin/studies/{study_id}/export/participants.csv",
             f"/admin/studies/{study_id}/export/demonstrations.zip"]
    for path in paths:
        assert participant.get(path).status_code == 403, path
        anonymous = httpx.get(system.gateway_url + "/api/v1" + path)
        assert anonymous.status_code == 401, path
        assert anonymous.json()["error"]["code"] == "unauthorized"
        assert experimenter.get(path).status_code == 200, path


def test_unknown_study_and_bad_queries(experimenter: httpx.Client) -> None:
    for path in ("/admin/studies/999999/overview", "/admin/studies/999999/export/history.csv",
                 "/admin/studies/999999/export/demonstrations.zip"):
        assert experimenter.get(path).status_code == 404, path
    assert experimenter.get("/admin/studies/1/export/policies.csv").status_code == 422
    assert experimenter.get("/admin/jobs", params={"state": "sleeping"}).status_code == 422
    assert experimenter.get("/admin/jobs", params={"limit": 0}).status_code == 422


def test_overview_counts_each_participant(experimenter: httpx.Client, filled_study: dict) -> None:
    study = filled_study["study"]
    response = experimenter.get(f"/admin/studies/{study['id']}/overview")
    assert response.status_code == 200, response.text
    body = response.json()
    assert body["study_id"] == study["id"] and body["min_tests"] == 3
    rows = {row["id"]: row for row in body["participants"]}
    teacher = rows[filled_study["teacher"].participant_id]
    assert teacher["stage"] == "teaching" and teacher["joined"] is True
    assert (teacher["taught"], teacher["trained"], teacher["withdrawn"]) == (True, False, False)
    assert teacher["practice"] is None and teacher["submission"] is None
    assert (teacher["demonstrations_used"], teacher["demonstrations_total"]) == (1, 2)
    assert (teacher["demonstration_steps_used"], teacher["demonstration_steps_total"]) == (30, 42)
    assert (teacher["instructions_used"], teacher["instructions_total"]) == (1, 2)
    assert teacher["tests_done"] == 0 and teacher["last_nominal_eas"] is None
    assert teacher["last_activity_at"] is not None and teacher["current_job"] is None
    baseline = rows[filled_study["baseline"].participant_id]
    assert baseline["instructions_used"] is None and baseline["instructions_total"] is None
    assert (baseline["demonstrations_used"], baseline["demonstration_steps_total"]) == (1, 20)
    absent = rows[filled_study["absent"]["id"]]
    # A study without a protocol has its participants teaching from enrolment on; whether
    # they joined is its own field.
    assert absent["stage"] == "teaching" and absent["joined"] is False
    assert absent["taught"] is False and body["has_protocol"] is False
    assert absent["last_activity_at"] is None and absent["demonstrations_total"] == 0


def test_job_queue_lists_a_queued_train_and_test(experimenter: httpx.Client,
                                                 filled_study: dict) -> None:
    teacher = filled_study["teacher"]
    started = teacher.post("/train-and-test")
    assert started.status_code == 202, started.text
    job_id = started.json()["id"]
    queue = experimenter.get("/admin/jobs", params={"kind": "train_and_test", "limit": 50})
    assert queue.status_code == 200, queue.text
    listed = {job["id"]: job for job in queue.json()}
    assert job_id in listed
    assert listed[job_id]["participant_id"] == teacher.participant_id
    assert listed[job_id]["wait_seconds"] >= 0.0
    assert all(job["kind"] == "train_and_test" for job in queue.json())
    stamps = [job["created_at"] for job in queue.json()]
    assert stamps == sorted(stamps, reverse=True)
    row = next(r for r in experimenter.get(
        f"/admin/studies/{filled_study['study']['id']}/overview").json()["participants"]
        if r["id"] == teacher.participant_id)
    job = experimenter.get(f"/admin/jobs/{job_id}").json()
    if job["state"] in ("queued", "running"):
        assert row["current_job"]["id"] == job_id
    else:  # a worker of another test in this session may have run it already
        assert row["current_job"] is None or row["current_job"]["id"] != job_id


def _csv(experimenter: httpx.Client, study_id: int, table: str) -> list[dict[str, str]]:
    response = experimenter.get(f"/admin/studies/{study_id}/export/{table}.csv")
    assert response.status_code == 200, response.text
    assert response.headers["content-type"].startswith("text/csv")
    assert f"study-{study_id}-{table}.csv" in response.headers["content-disposition"]
    return list(csv.DictReader(io.StringIO(response.text)))


def test_csv_tables(experimenter: httpx.Client, filled_study: dict) -> None:
    study_id = filled_study["study"]["id"]
    teacher_id = filled_study["teacher"].participant_id
    people = _csv(experimenter, study_id, "participants")
    assert len(people) == 3
    assert list(people[0])[:4] == ["study_id", "study_name", "id", "label"]
    assert {p["id"] for p in people} >= {str(teacher_id),
                                                      str(filled_study["absent"]["id"])}
    assert next(p for p in people if p["label"] == "absent")["joined_at"] == ""
    instructions = _csv(experimenter, study_id, "instructions")
    assert sorted((i["text"], i["used"]) for i in instructions) == [
        ("slow down before sharp turns", "False"), ("stay near the centre", "True")]
    demos = _csv(experimenter, study_id, "demonstrations")
    assert sorted(int(d["length"]) for d in demos) == [12, 20, 30]
    by_id = {int(d["id"]): d for d in demos}
    assert {d["participant_id"] for d in demos} == {str(teacher_id),
                                                    str(filled_study["baseline"].participant_id)}
    assert by_id[filled_study["ids"]["b"]]["used"] == "False"
    assert json.loads(by_id[filled_study["ids"]["a"]]["start"]) == \
        filled_study["demos"]["a"].start.to_dict()
    history = _csv(experimenter, study_id, "history")
    assert list(history) == [] and experimenter.get(
        f"/admin/studies/{study_id}/export/history.csv").text.startswith("study_id,")


def test_demonstrations_zip_round_trips(experimenter: httpx.Client, filled_study: dict) -> None:
    study_id = filled_study["study"]["id"]
    response = experimenter.get(f"/admin/studies/{study_id}/export/demonstrations.zip")
    assert response.status_code == 200, response.text
    archive = zipfile.ZipFile(io.BytesIO(response.content))
    root = f"interpretrt/study-{study_id}-v0/data"
    meta = json.loads(archive.read(f"{root}/metadata.json"))
    assert (meta["total_episodes"], meta["total_steps"], meta["data_format"]) == (3, 62, "arrow")
    assert json.loads(meta["action_space"])["shape"] == [3]
    by_id = {filled_study["ids"][k]: filled_study["demos"][k] for k in "abc"}
    for episode in range(3):
        info = json.loads(archive.read(f"{root}/{episode}/metadata.json"))
        original = by_id[info["interpretrt"]["demonstration_id"]]
        assert info["total_steps"] == len(original) and info["id"] == episode
        table = pa.ipc.open_file(archive.read(f"{root}/{episode}/part-0.arrow")).read_all()
        steps = len(original)
        assert table.num_rows == steps + 1
        observations = table.column("observations").combine_chunks()
        tiles = np.stack(observations.field("tiles").to_numpy(zero_copy_only=False))
        indicators = np.stack(observations.field("indicators").to_numpy(zero_copy_only=False))
        actions = np.stack(table.column("actions").to_numpy(zero_copy_only=False))
        np.testing.assert_array_equal(tiles[:steps].reshape(steps, 8, 7), original.tiles)
        np.testing.assert_array_equal(indicators[:steps], original.indicators)
        np.testing.assert_array_equal(actions[:steps], original.actions)
        ends = np.asarray(table.column("truncations")) | np.asarray(table.column("terminations"))
        assert ends.tolist() == [False] * (steps - 1) + [True, False]
    only_used = experimenter.get(f"/admin/studies/{study_id}/export/demonstrations.zip",
                                 params={"used": "true"})
    used_meta = json.loads(zipfile.ZipFile(io.BytesIO(only_used.content))
                           .read(f"{root}/metadata.json"))
    assert (used_meta["total_episodes"], used_meta["total_steps"]) == (2, 50)


def test_minari_loads_the_export(experimenter: httpx.Client, filled_study: dict,
                                 tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Minari itself (when installed) reads the unzipped export as one of its datasets."""
    minari = pytest.importorskip("minari")
    pytest.importorskip("PIL")  # Minari's arrow storage imports Pillow
    study_id = filled_study["study"]["id"]
    response = experimenter.get(f"/admin/studies/{study_id}/export/demonstrations.zip")
    zipfile.ZipFile(io.BytesIO(response.content)).extractall(tmp_path)
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    dataset = minari.load_dataset(f"interpretrt/study-{study_id}-v0")
    assert (dataset.total_episodes, dataset.total_steps) == (3, 62)
    originals = {filled_study["ids"][k]: filled_study["demos"][k] for k in "abc"}
    metadata = dataset.storage.get_episode_metadata(range(3))
    for episode, info in zip(dataset.iterate_episodes(), metadata, strict=True):
        original = originals[info["interpretrt"]["demonstration_id"]]
        np.testing.assert_array_equal(episode.actions, original.actions)
        np.testing.assert_array_equal(episode.observations["tiles"][:-1], original.tiles)
        assert episode.truncations[-1] and not episode.terminations.any()
