"""Result writes through a real store process on each backend: one policy per job, one rollout
per (job, purpose) and one history entry per policy, however often a stage writes them, and no
write at all from a claim that a newer attempt took over (`interpretrt.store.result_keys`)."""

from __future__ import annotations

import json
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from interpretrt.store_api import schemas as s
from interpretrt.store_api.client import TOKEN_HEADER, StoreClient
from interpretrt.store_api.errors import Conflict, InvalidInput, StoreError
from tests.store import payloads
from tests.store.servers import StoreServer
from tests.store.test_jobs import _race


@pytest.fixture(scope="module")
def second_server(database_url: str, token: str, server: StoreServer,
                  tmp_path_factory: pytest.TempPathFactory) -> Iterator[StoreServer]:
    """Another store process on the same database, for writes that race."""
    store = StoreServer(database_url, token, Path(tmp_path_factory.mktemp("keys-2")) / "log")
    yield store
    store.stop()


def _participant(client: StoreClient) -> int:
    study = client.create_study(f"result keys {uuid.uuid4().hex[:8]}")
    return client.create_participant(study.id, condition="baseline").id


def _claimed_job(client: StoreClient, participant_id: int, kind: s.JobKind = "train",
                 lease_seconds: float = 300.0) -> s.Job:
    job = client.create_job(kind, id=f"keys-{uuid.uuid4().hex[:12]}",
                            participant_id=participant_id, lease_seconds=lease_seconds)
    return client.claim_job(job.id, worker="worker-a")


def _rollout_meta(job: s.Job, eas: float = 30.0) -> dict[str, object]:
    return {"purpose": "train_and_test", "job_id": job.id, "attempt": job.attempts,
            "track_seed": 3, "eas": eas}


def test_a_stage_that_writes_twice_gets_one_row_of_each(client: StoreClient) -> None:
    participant_id = _participant(client)
    train = _claimed_job(client, participant_id)
    meta = {"kind": "mlp", "job_id": train.id, "attempt": train.attempts}
    policy = client.create_policy(participant_id, meta, payloads.weights())
    again = client.create_policy(participant_id, meta, payloads.weights(value=0.1))
    assert again.id == policy.id
    assert [p.id for p in client.list_policies(participant_id)] == [policy.id]

    test = _claimed_job(client, participant_id, kind="rollout")
    rollout = client.create_rollout(policy.id, _rollout_meta(test))
    assert client.create_rollout(policy.id, _rollout_meta(test, eas=99.0)) == rollout
    evaluation = client.create_rollout(policy.id, {**_rollout_meta(test), "purpose": "evaluation"})
    assert evaluation.id != rollout.id  # another purpose is another key
    entry = client.add_history(participant_id, policy.id, nominal_eas=30.0,
                               rollout_id=rollout.id, job_id=test.id, attempt=test.attempts)
    assert client.add_history(participant_id, policy.id, nominal_eas=99.0, rollout_id=rollout.id,
                              job_id=test.id, attempt=test.attempts) == entry
    assert entry.job_id == test.id
    assert [h.id for h in client.history(participant_id)] == [entry.id]
    assert client.get_participant(participant_id).tested_count == 1


def test_the_second_write_answers_200_with_the_same_row(server: StoreServer, token: str,
                                                        client: StoreClient) -> None:
    participant_id = _participant(client)
    policy = client.create_policy(participant_id, {"kind": "mlp"}, payloads.weights())
    job = _claimed_job(client, participant_id, kind="rollout")
    with httpx.Client(base_url=server.url, headers={TOKEN_HEADER: token}) as http:
        answers = [http.post(f"/policies/{policy.id}/rollouts",
                             data={"meta": json.dumps(_rollout_meta(job))}) for _ in range(2)]
        entries = [http.post(f"/participants/{participant_id}/history",
                             json={"policy_id": policy.id, "job_id": job.id}) for _ in range(2)]
    assert [a.status_code for a in answers] == [201, 200]
    assert answers[0].json() == answers[1].json()
    assert [e.status_code for e in entries] == [201, 200]
    assert entries[0].json() == entries[1].json()


def test_policies_without_a_job_are_not_keyed(client: StoreClient) -> None:
    participant_id = _participant(client)
    first = client.create_policy(participant_id, {"kind": "mlp"}, payloads.weights())
    second = client.create_policy(participant_id, {"kind": "mlp"}, payloads.weights())
    assert first.id != second.id


def test_a_write_from_a_lost_claim_is_refused_and_stores_nothing(client: StoreClient) -> None:
    participant_id = _participant(client)
    policy = client.create_policy(participant_id, {"kind": "mlp"}, payloads.weights())
    stalled = _claimed_job(client, participant_id, kind="rollout", lease_seconds=0.5)
    time.sleep(0.8)  # the stalled worker's lease runs out; another worker claims the job
    current = client.claim_job(stalled.id, worker="worker-b")
    assert current.attempts == stalled.attempts + 1

    with pytest.raises(Conflict, match="no longer holds it") as refused:
        client.create_rollout(policy.id, _rollout_meta(stalled))
    assert refused.value.code == "claim_lost"
    assert refused.value.details == {"state": "running", "attempts": current.attempts}
    with pytest.raises(Conflict) as refused_entry:
        client.add_history(participant_id, policy.id, job_id=stalled.id,
                           attempt=stalled.attempts)
    assert refused_entry.value.code == "claim_lost"
    with pytest.raises(Conflict) as refused_update:
        client.update_policy(policy.id, nominal_eas=99.0, job_id=stalled.id,
                             attempt=stalled.attempts)
    assert refused_update.value.code == "claim_lost"
    assert client.get_policy(policy.id).nominal_eas is None
    train = _claimed_job(client, participant_id, lease_seconds=0.5)
    time.sleep(0.8)
    client.claim_job(train.id, worker="worker-b")
    with pytest.raises(Conflict) as refused_policy:
        client.create_policy(participant_id, {"kind": "mlp", "job_id": train.id,
                                              "attempt": train.attempts}, payloads.weights())
    assert refused_policy.value.code == "claim_lost"
    assert client.list_rollouts(policy.id) == [] and client.history(participant_id) == []
    assert [p.id for p in client.list_policies(participant_id)] == [policy.id]

    rollout = client.create_rollout(policy.id, _rollout_meta(current))  # the new claim writes
    assert client.get_participant(participant_id).tested_count == 1
    with pytest.raises(Conflict) as after_takeover:  # the old claim's retry still gets nothing
        client.create_rollout(policy.id, _rollout_meta(stalled))
    assert after_takeover.value.code == "claim_lost"
    assert client.list_rollouts(policy.id) == [rollout]


def test_a_write_after_the_job_finished_is_refused(client: StoreClient) -> None:
    participant_id = _participant(client)
    policy = client.create_policy(participant_id, {"kind": "mlp"}, payloads.weights())
    job = _claimed_job(client, participant_id, kind="rollout")
    client.complete_job(job.id, result={})
    with pytest.raises(Conflict) as refused:
        client.create_rollout(policy.id, _rollout_meta(job))
    assert refused.value.code == "claim_lost" and "succeeded" in refused.value.message


def test_a_job_key_cannot_be_reused_for_another_row(client: StoreClient) -> None:
    participant_id, other_id = _participant(client), _participant(client)
    job = _claimed_job(client, participant_id)
    client.create_policy(participant_id, {"kind": "mlp", "job_id": job.id}, payloads.weights())
    with pytest.raises(Conflict) as taken:
        client.create_policy(other_id, {"kind": "mlp", "job_id": job.id}, payloads.weights())
    assert taken.value.code == "job_id_taken"


def test_an_attempt_needs_its_job(client: StoreClient) -> None:
    participant_id = _participant(client)
    with pytest.raises(InvalidInput, match="without job_id"):
        client.create_policy(participant_id, {"kind": "mlp", "attempt": 1}, payloads.weights())


@pytest.mark.slow
def test_racing_writes_of_one_key_keep_one_row(client: StoreClient, server: StoreServer,
                                               second_server: StoreServer, token: str) -> None:
    urls = [server.url, second_server.url]
    participant_id = _participant(client)
    policy = client.create_policy(participant_id, {"kind": "mlp"}, payloads.weights())
    for _ in range(5):
        job = _claimed_job(client, participant_id, kind="rollout")
        outcomes = _race(urls, token, lambda own, i, job=job: own.create_rollout(
            policy.id, _rollout_meta(job, eas=float(i))), contenders=4)
        assert not any(isinstance(o, StoreError) for o in outcomes), outcomes
        assert len({o.id for o in outcomes}) == 1
    assert len(client.list_rollouts(policy.id)) == 5
