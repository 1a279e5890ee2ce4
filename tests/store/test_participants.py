"""Studies, participants, tokens, agents, history and submission, through a real store process
on each backend; plus the token guard and the error shape."""

from __future__ import annotations

import threading
import uuid

import httpx
import pytest
from sqlalchemy import select

from interpretrt.store.database import make_engine
from interpretrt.store.migrate import head_revision
from interpretrt.store.models import ParticipantRow
from interpretrt.store_api.client import TOKEN_HEADER, StoreClient
from interpretrt.store_api.errors import Conflict, InvalidInput, NotFound, Unauthorized
from tests.store import payloads
from tests.store.servers import StoreServer


def _name(prefix: str) -> str:
    return f"{prefix}-{uuid.uuid4().hex[:8]}"


def test_health_is_open_and_names_the_revision(server: StoreServer, backend: str) -> None:
    body = httpx.get(f"{server.url}/health").json()
    assert body["status"] == "ok" and body["revision"] == head_revision()
    assert body["database"] == ("sqlite" if backend == "sqlite" else "postgresql")


def test_every_other_route_needs_the_token(server: StoreServer, client: StoreClient) -> None:
    study = client.create_study(_name("guarded"))
    for headers in ({}, {TOKEN_HEADER: "wrong-token-value"}):
        response = httpx.get(f"{server.url}/studies/{study.id}", headers=headers)
        assert response.status_code == 401
        error = response.json()["error"]
        assert error["code"] == "unauthorized" and TOKEN_HEADER in error["message"]
    with StoreClient(server.url, "wrong-token-value") as stranger, pytest.raises(Unauthorized):
        stranger.list_studies()
    jobs_before = len(client.list_jobs(limit=1000))
    refused = httpx.post(f"{server.url}/jobs", json={"kind": "train"})
    assert refused.status_code == 401
    assert len(client.list_jobs(limit=1000)) == jobs_before


def test_errors_share_one_shape(server: StoreServer, token: str) -> None:
    headers = {TOKEN_HEADER: token}
    for response in (httpx.get(f"{server.url}/no/such/route", headers=headers),
                     httpx.get(f"{server.url}/studies/999999", headers=headers),
                     httpx.post(f"{server.url}/studies", headers=headers, json={"name": ""})):
        error = response.json()["error"]
        assert set(error) == {"code", "message", "details"} and error["message"]
        assert response.status_code in (404, 422)


def test_unknown_fields_are_refused_and_nothing_is_stored(client: StoreClient,
                                                          server: StoreServer,
                                                          token: str) -> None:
    before = len(client.list_studies())
    name = _name("typo")
    for body, word in (({"name": name, "blocksize": 4}, "blocksize"),
                       ({"name": name, "block_size": 5}, "even"),
                       ({"name": "   "}, "blank")):
        response = httpx.post(f"{server.url}/studies", headers={TOKEN_HEADER: token}, json=body)
        assert response.status_code == 422
        assert word in response.json()["error"]["message"]
    assert len(client.list_studies()) == before
    assert all(study.name != name for study in client.list_studies())


def test_duplicate_study_names_conflict(client: StoreClient) -> None:
    name = _name("twice")
    client.create_study(name)
    with pytest.raises(Conflict, match="exists"):
        client.create_study(name)


def test_blocked_assignment_keeps_groups_equal(client: StoreClient) -> None:
    study = client.create_study(_name("blocked"), assignment="blocked", block_size=4, seed=3)
    conditions = [client.create_participant(study.id).condition for _ in range(8)]
    assert conditions[:4].count("interpret") == 2 and conditions.count("interpret") == 4
    assert client.get_study(study.id).participants_per_condition == {"interpret": 4,
                                                                     "baseline": 4}


def test_concurrent_enrolment_hands_out_distinct_slots(client: StoreClient,
                                                       server: StoreServer, token: str) -> None:
    study = client.create_study(_name("rush"), assignment="alternate")
    results: list[int | None] = []
    lock = threading.Lock()
    barrier = threading.Barrier(8)

    def enrol() -> None:
        with StoreClient(server.url, token) as own:
            barrier.wait()
            participant = own.create_participant(study.id)
        with lock:
            results.append(participant.enrolment_index)

    threads = [threading.Thread(target=enrol) for _ in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert sorted(i for i in results if i is not None) == list(range(8))
    assert client.get_study(study.id).participants_per_condition == {"interpret": 4,
                                                                     "baseline": 4}


def test_override_condition_takes_no_slot(client: StoreClient) -> None:
    study = client.create_study(_name("override"), assignment="alternate", seed=0)
    chosen = client.create_participant(study.id, label="pilot", condition="baseline")
    assert chosen.condition == "baseline" and chosen.enrolment_index is None
    assert client.create_participant(study.id).condition == "interpret"


def test_join_issues_a_token_and_stores_only_its_hash(client: StoreClient,
                                                      database_url: str) -> None:
    study = client.create_study(_name("join"))
    participant = client.create_participant(study.id, label="P01")
    typed = participant.join_code.lower().replace("-", " ")
    first = client.join(typed)
    assert first.participant.id == participant.id and first.participant.joined_at is not None
    assert client.authenticate(first.token).id == participant.id
    engine = make_engine(database_url)
    try:
        with engine.connect() as connection:
            row = connection.execute(select(ParticipantRow.__table__)
                                     .where(ParticipantRow.id == participant.id)).one()
    finally:
        engine.dispose()
    assert first.token not in [str(value) for value in row]
    second = client.join(participant.join_code)
    with pytest.raises(Unauthorized):
        client.authenticate(first.token)  # re-joining replaced the earlier token
    assert client.authenticate(second.token).id == participant.id


def test_bad_and_unknown_join_codes(client: StoreClient) -> None:
    with pytest.raises(InvalidInput, match="8 letters"):
        client.join("12")
    with pytest.raises(NotFound):
        client.join("ZZZZ-ZZZZ")
    with pytest.raises(Unauthorized):
        client.authenticate("never-issued-token")


def test_agents_follow_the_condition(client: StoreClient) -> None:
    study = client.create_study(_name("agents"), assignment="alternate", seed=0)
    interpret = client.create_participant(study.id)
    baseline = client.create_participant(study.id)
    assert client.get_agent(interpret.id).kind == "structured"
    assert client.get_agent(baseline.id).kind == "mlp"
    agent = client.set_structure(interpret.id, {"variables": "v", "description": "d",
                                                "connections": "c", "code": "class P: pass",
                                                "instructions": ["stay centred"]})
    assert agent.structure_version == 1 and agent.structure is not None
    assert agent.structure["instructions"] == ["stay centred"]
    with pytest.raises(Conflict, match="baseline"):
        client.set_structure(baseline.id, {"code": "class P: pass"})


def _tested_participant(client: StoreClient, tests: int) -> tuple[int, int]:
    study = client.create_study(_name("submit"), min_tests=4)
    participant = client.create_participant(study.id, condition="baseline")
    policy = client.create_policy(participant.id, {"kind": "mlp"}, payloads.weights())
    for _ in range(tests):
        client.create_rollout(policy.id, {"purpose": "test", "track_seed": 1, "eas": 30.0})
    return participant.id, policy.id


def test_submission_is_refused_until_tested_four_times(client: StoreClient) -> None:
    participant_id, policy_id = _tested_participant(client, tests=3)
    with pytest.raises(Conflict, match="at least 4") as refused:
        client.submit(participant_id, policy_id)
    assert refused.value.details == {"tested": 3, "required": 4}
    assert client.get_participant(participant_id).submitted_policy_id is None
    policy = client.get_policy(policy_id)
    client.create_rollout(policy.id, {"purpose": "evaluation", "track_seed": 2})
    assert client.get_participant(participant_id).tested_count == 3  # evaluations do not count
    client.create_rollout(policy.id, {"purpose": "train_and_test", "track_seed": 1})
    submitted = client.submit(participant_id, policy_id)
    assert submitted.submitted_policy_id == policy_id and submitted.tested_count == 4
    assert client.submit(participant_id, policy_id).submitted_at == submitted.submitted_at
    other = client.create_policy(participant_id, {"kind": "mlp"}, payloads.weights())
    with pytest.raises(Conflict, match="final"):
        client.submit(participant_id, other.id)


def test_history_has_one_entry_per_train_and_test(client: StoreClient) -> None:
    participant_id, policy_id = _tested_participant(client, tests=0)
    rollout = client.create_rollout(policy_id, {"purpose": "train_and_test", "track_seed": 5,
                                                "eas": 41.5}, thumbnail=payloads.png())
    entry = client.add_history(participant_id, policy_id, nominal_eas=41.5,
                               rollout_id=rollout.id)
    history = client.history(participant_id)
    assert [(h.policy_id, h.nominal_eas, h.rollout_id) for h in history] == [
        (policy_id, 41.5, rollout.id)]
    assert history[0].id == entry.id
    assert client.rollout_thumbnail(rollout.id) == payloads.png()
    with pytest.raises(NotFound):
        client.add_history(participant_id, policy_id + 10_000)
    assert len(client.history(participant_id)) == 1


def test_the_client_refuses_bad_input_with_the_same_exceptions(client: StoreClient) -> None:
    name = _name("client-side")
    with pytest.raises(InvalidInput, match="even") as refused:
        client.create_study(name, block_size=5)
    assert refused.value.code == "invalid_input" and refused.value.details
    with pytest.raises(InvalidInput, match="colour"):
        client.create_study(name, colour="red")
    assert all(study.name != name for study in client.list_studies())
