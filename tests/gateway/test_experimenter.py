"""The experimenter's own routes: studies and enrolment, evaluations refused without a policy,
and the admin job route."""

from __future__ import annotations

import httpx

from tests.gateway.conftest import ParticipantFactory


def test_studies_and_balanced_enrolment(experimenter: httpx.Client) -> None:
    study = experimenter.post("/studies", json={"name": "balance", "assignment": "alternate"})
    assert study.status_code == 201, study.text
    study_id = study.json()["id"]
    enrolled = [experimenter.post(f"/studies/{study_id}/participants", json={}).json()
                for _ in range(4)]
    assert sorted(p["condition"] for p in enrolled) == ["baseline", "baseline",
                                                        "interpret", "interpret"]
    assert len({p["join_code"] for p in enrolled}) == 4
    listed = experimenter.get(f"/studies/{study_id}/participants").json()
    assert [p["id"] for p in listed] == [p["id"] for p in enrolled]
    assert experimenter.get(f"/studies/{study_id}").json()["enrolled"] == 4


def test_bad_study_bodies_and_unknown_ids(experimenter: httpx.Client) -> None:
    assert experimenter.post("/studies", json={"name": ""}).status_code == 422
    assert experimenter.post("/studies", json={"name": "x", "block_size": 3}).status_code == 422
    assert experimenter.post("/studies", json={"name": "x", "nmae": "y"}).status_code == 422
    assert experimenter.get("/studies/999999").status_code == 404
    assert experimenter.post("/studies/999999/participants", json={}).status_code == 404
    assert experimenter.get("/participants/999999").status_code == 404
    assert experimenter.get("/admin/jobs/0123456789abcdef0123456789abcdef").status_code == 404


def test_evaluation_needs_a_trained_policy(experimenter: httpx.Client,
                                           participants: ParticipantFactory) -> None:
    client = participants("baseline")
    path = f"/admin/participants/{client.participant_id}/evaluations"  # type: ignore[attr-defined]
    refused = experimenter.post(path, json={"profile": "quick"})
    assert refused.status_code == 409, refused.text
    assert refused.json()["error"]["code"] == "no_policy"
    assert experimenter.post(path, json={"profile": "huge"}).status_code == 422
    assert client.post(path, json={"profile": "quick"}).status_code == 403
