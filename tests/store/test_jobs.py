"""Jobs through real store processes on each backend: the state machine, idempotent create and
completion, leases and the reconciler's listings, and claim races between two store processes
that share one database (exactly one claimer wins)."""

from __future__ import annotations

import json
import threading
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from interpretrt.store_api.client import TOKEN_HEADER, StoreClient
from interpretrt.store_api.errors import Conflict, InvalidInput, NotFound, StoreError
from tests.store.servers import StoreServer


@pytest.fixture(scope="module")
def second_server(database_url: str, token: str, server: StoreServer,
                  tmp_path_factory: pytest.TempPathFactory) -> Iterator[StoreServer]:
    """Another store process on the same database (its migrations find the schema at head)."""
    log = Path(tmp_path_factory.mktemp("store-log-2")) / "store.log"
    store = StoreServer(database_url, token, log)
    yield store
    store.stop()


def test_job_lifecycle(client: StoreClient) -> None:
    job = client.create_job("train", payload={"policy_kind": "mlp"})
    assert (job.state, job.attempts, job.progress, job.deadline) == ("queued", 0, 0.0, None)
    claimed = client.claim_job(job.id, worker="trainer-1")
    assert (claimed.state, claimed.attempts, claimed.worker) == ("running", 1, "trainer-1")
    assert claimed.started_at is not None and claimed.deadline is not None
    with pytest.raises(Conflict, match="trainer-1") as refused:
        client.claim_job(job.id, worker="trainer-2")
    assert refused.value.code == "job_running"
    client.report_progress(job.id, 0.1, stage="load", attempt=1)
    time.sleep(0.05)
    moved = client.report_progress(job.id, 0.5, stage="train", message="batch 400 of 800")
    assert moved.deadline is not None and moved.deadline >= claimed.deadline
    assert moved.stage == "train" and moved.message == "batch 400 of 800"
    assert moved.stage_timings["load"] >= 0.04
    done = client.complete_job(job.id, {"policy_id": 12}, timings={"upload": 0.25})
    assert (done.state, done.progress, done.result) == ("succeeded", 1.0, {"policy_id": 12})
    assert set(done.stage_timings) == {"load", "train", "upload"}
    assert done.finished_at is not None and done.deadline is None
    again = client.complete_job(job.id, {"policy_id": 99})
    assert again.result == {"policy_id": 12} and again.finished_at == done.finished_at
    with pytest.raises(Conflict, match="succeeded"):
        client.fail_job(job.id, "too late")
    with pytest.raises(Conflict):
        client.report_progress(job.id, 0.9)


def test_create_is_idempotent_by_id(client: StoreClient, server: StoreServer,
                                    token: str) -> None:
    job_id = f"celery-{uuid.uuid4()}"
    body = {"kind": "rollout", "id": job_id, "payload": {"track_seed": 3}}
    first = httpx.post(f"{server.url}/jobs", headers={TOKEN_HEADER: token}, json=body)
    second = httpx.post(f"{server.url}/jobs", headers={TOKEN_HEADER: token}, json=body)
    assert (first.status_code, second.status_code) == (201, 200)
    assert first.json()["created_at"] == second.json()["created_at"]
    assert client.create_job("rollout", id=job_id).id == job_id
    with pytest.raises(Conflict, match="taken"):
        client.create_job("train", id=job_id)
    assert len(client.list_jobs(kind="rollout", limit=1000)) == len(
        {j.id for j in client.list_jobs(kind="rollout", limit=1000)})


def test_create_refuses_bad_input(client: StoreClient, server: StoreServer, token: str) -> None:
    with pytest.raises(InvalidInput, match="parent"):
        client.create_job("train", parent_id="no-such-parent")
    with pytest.raises(InvalidInput, match="participant"):
        client.create_job("train", participant_id=10**9)
    raw = json.dumps({"kind": "train", "id": "nan-payload-job", "payload": {"x": float("nan")}})
    response = httpx.post(f"{server.url}/jobs", content=raw,
                          headers={TOKEN_HEADER: token, "Content-Type": "application/json"})
    assert response.status_code == 422 and "NaN" in response.json()["error"]["message"]
    with pytest.raises(NotFound):
        client.get_job("nan-payload-job")
    response = httpx.post(f"{server.url}/jobs", headers={TOKEN_HEADER: token},
                          json={"kind": "dance"})
    assert response.status_code == 422 and "kind" in response.json()["error"]["message"]


def test_jobs_live_in_the_database_not_in_a_store_process(client: StoreClient,
                                                          second_server: StoreServer,
                                                          token: str) -> None:
    job = client.create_job("train_and_test", payload={"participant": "P03"})
    with StoreClient(second_server.url, token) as other:
        seen = other.get_job(job.id)
        assert (seen.kind, seen.payload, seen.created_at) == (
            "train_and_test", {"participant": "P03"}, job.created_at)
        other.claim_job(job.id, "worker-on-replica-2")
    assert client.get_job(job.id).worker == "worker-on-replica-2"


def test_job_chains(client: StoreClient) -> None:
    parent = client.create_job("train_and_test")
    children = [client.create_job(kind, parent_id=parent.id) for kind in ("train", "rollout")]
    listed = client.list_jobs(parent_id=parent.id)
    assert {j.id for j in listed} == {c.id for c in children}
    assert all(j.parent_id == parent.id for j in listed)


def test_retryable_failure_requeues_until_attempts_run_out(client: StoreClient) -> None:
    job = client.create_job("restructure", max_attempts=2)
    client.claim_job(job.id, "restructurer-1")
    retried = client.fail_job(job.id, "the LLM endpoint timed out", retryable=True)
    assert (retried.state, retried.worker, retried.error) == (
        "queued", None, "the LLM endpoint timed out")
    client.claim_job(job.id, "restructurer-2")
    failed = client.fail_job(job.id, "the LLM endpoint timed out again", retryable=True)
    assert failed.state == "failed" and failed.attempts == 2 and failed.finished_at is not None
    assert client.fail_job(job.id, "once more").error == "the LLM endpoint timed out again"
    with pytest.raises(Conflict, match="failed"):
        client.complete_job(job.id, {})


def test_a_lost_worker_gives_the_job_back(client: StoreClient) -> None:
    job = client.create_job("evaluate", lease_seconds=0.3)
    client.claim_job(job.id, "worker-a")
    time.sleep(0.45)
    listing = client.reconcile_listing(queued_older_than_s=3600)
    assert job.id in {j.id for j in listing.running_past_deadline}
    second = client.claim_job(job.id, "worker-b")
    assert (second.attempts, second.worker) == (2, "worker-b")
    with pytest.raises(Conflict, match="superseded") as stale:
        client.report_progress(job.id, 0.5, attempt=1)
    assert stale.value.code == "stale_attempt"
    with pytest.raises(Conflict, match="superseded"):
        client.fail_job(job.id, "worker-a gave up", attempt=1)
    assert client.report_progress(job.id, 0.5, attempt=2).state == "running"


def test_requeue_of_lost_jobs_and_exhausted_attempts(client: StoreClient) -> None:
    job = client.create_job("train", lease_seconds=0.2, max_attempts=1)
    client.claim_job(job.id, "worker-a")
    with pytest.raises(Conflict, match="running"):
        client.requeue_job(job.id)  # still within its lease
    time.sleep(0.3)
    with pytest.raises(Conflict, match="attempts") as exhausted:
        client.claim_job(job.id, "worker-b")
    assert exhausted.value.code == "attempts_exhausted"
    given_up = client.requeue_job(job.id)
    assert given_up.state == "failed" and "lost" in (given_up.error or "")

    lost = client.create_job("train", lease_seconds=0.2, max_attempts=3)
    client.claim_job(lost.id, "worker-a")
    time.sleep(0.3)
    back = client.requeue_job(lost.id)
    assert (back.state, back.worker, back.resends, back.attempts) == ("queued", None, 1, 1)


def _claim_with_heartbeat(server: StoreServer, token: str, job_id: str, worker: str,
                          heartbeat_s: float) -> httpx.Response:
    return httpx.post(f"{server.url}/jobs/{job_id}/claim", headers={TOKEN_HEADER: token},
                      params={"heartbeat_s": heartbeat_s}, json={"worker": worker})


def test_a_silent_worker_loses_its_claim_after_the_heartbeat_window(
        client: StoreClient, server: StoreServer, token: str) -> None:
    job = client.create_job("train", lease_seconds=3600)  # the lease alone would wait an hour
    assert _claim_with_heartbeat(server, token, job.id, "worker-a", 0.4).status_code == 200
    with pytest.raises(Conflict, match="heartbeat due by") as held:
        client.claim_job(job.id, "worker-b")
    assert held.value.details["heartbeat_deadline"] is not None
    time.sleep(0.6)  # no beat: the window closed while the lease runs
    listing = client.reconcile_listing(queued_older_than_s=3600)
    assert job.id in {j.id for j in listing.running_past_deadline}
    second = client.claim_job(job.id, "worker-b")  # no window asked: the lease alone
    assert (second.attempts, second.worker) == (2, "worker-b")
    with pytest.raises(Conflict) as stale:
        client.report_progress(job.id, 0.5, attempt=1)
    assert stale.value.code == "stale_attempt"
    time.sleep(0.6)
    assert job.id not in {j.id for j in client.reconcile_listing(3600).running_past_deadline}


def test_beats_renew_the_heartbeat_window(client: StoreClient, server: StoreServer,
                                          token: str) -> None:
    job = client.create_job("train", lease_seconds=3600)
    # generous margins: a loaded machine may take a second to answer a request
    assert _claim_with_heartbeat(server, token, job.id, "worker-a", 5.0).status_code == 200
    for _ in range(2):  # 6 s in all, more than one window, beating every 3 s
        time.sleep(3.0)
        client.report_progress(job.id, 0.1, attempt=1)
    assert job.id not in {j.id for j in client.reconcile_listing(3600).running_past_deadline}
    with pytest.raises(Conflict, match="running"):
        client.requeue_job(job.id)
    done = client.complete_job(job.id, {"ok": True})
    assert done.state == "succeeded"


def test_a_job_lost_by_heartbeat_is_given_back_once(client: StoreClient, server: StoreServer,
                                                    token: str) -> None:
    job = client.create_job("rollout", lease_seconds=3600, max_attempts=3)
    assert _claim_with_heartbeat(server, token, job.id, "worker-a", 0.3).status_code == 200
    time.sleep(0.5)
    back = client.requeue_job(job.id)
    assert (back.state, back.worker, back.resends, back.deadline) == ("queued", None, 1, None)
    assert job.id not in {j.id for j in client.reconcile_listing(3600).running_past_deadline}
    retaken = client.claim_job(job.id, "worker-b")
    assert retaken.attempts == 2


def test_a_heartbeat_window_must_be_positive_and_bounded(client: StoreClient,
                                                         server: StoreServer,
                                                         token: str) -> None:
    job = client.create_job("train")
    for bad in (0, -1, 10**6):
        answer = _claim_with_heartbeat(server, token, job.id, "worker-a", bad)
        assert answer.status_code == 422, answer.text
        assert "heartbeat_s" in answer.text
    assert client.get_job(job.id).state == "queued"


def test_reconciler_lists_jobs_queued_too_long(client: StoreClient) -> None:
    job = client.create_job("rollout")
    time.sleep(1.2)
    assert job.id in {j.id for j in client.reconcile_listing(1.0).queued_too_long}
    assert job.id not in {j.id for j in client.reconcile_listing(3600).queued_too_long}
    resent = client.requeue_job(job.id)
    assert resent.resends == 1 and resent.queued_at > job.queued_at
    # the requeue restarted its clock: a second of a stalled machine still cannot age it past 1 s
    assert job.id not in {j.id for j in client.reconcile_listing(1.0).queued_too_long}
    client.claim_job(job.id, "worker")
    assert job.id not in {j.id for j in client.reconcile_listing(0.0).queued_too_long}


def test_bad_results_are_refused_and_the_job_stays_running(client: StoreClient,
                                                           server: StoreServer,
                                                           token: str) -> None:
    job = client.create_job("train")
    client.claim_job(job.id, "worker")
    raw = json.dumps({"result": {"loss": float("nan")}})
    response = httpx.post(f"{server.url}/jobs/{job.id}/complete", content=raw,
                          headers={TOKEN_HEADER: token, "Content-Type": "application/json"})
    assert response.status_code == 422
    assert client.get_job(job.id).state == "running"
    with pytest.raises(InvalidInput):
        client.report_progress(job.id, 1.5)
    assert client.get_job(job.id).progress == 0.0


def _race(urls: list[str], token: str, action: Callable[[StoreClient, int], Any],
          contenders: int) -> list[Any]:
    """Run `action` from `contenders` threads at once (alternating store processes)."""
    barrier = threading.Barrier(contenders)
    outcomes: list[Any] = [None] * contenders

    def run(index: int) -> None:
        with StoreClient(urls[index % len(urls)], token) as own:
            barrier.wait()
            try:
                outcomes[index] = action(own, index)
            except StoreError as exc:
                outcomes[index] = exc

    threads = [threading.Thread(target=run, args=(i,)) for i in range(contenders)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    return outcomes


@pytest.mark.slow
def test_claim_races_have_exactly_one_winner(client: StoreClient, server: StoreServer,
                                             second_server: StoreServer, token: str) -> None:
    urls = [server.url, second_server.url]
    for round_number in range(10):
        job = client.create_job("train", payload={"round": round_number})
        outcomes = _race(urls, token, lambda own, i, job_id=job.id: own.claim_job(
            job_id, f"worker-{i}"), contenders=4)
        winners = [o for o in outcomes if not isinstance(o, StoreError)]
        losers = [o for o in outcomes if isinstance(o, StoreError)]
        assert len(winners) == 1, outcomes
        assert all(isinstance(o, Conflict) and o.code == "job_running" for o in losers), losers
        stored = client.get_job(job.id)
        assert stored.attempts == 1 and stored.worker == winners[0].worker


@pytest.mark.slow
def test_racing_completions_keep_one_result(client: StoreClient, server: StoreServer,
                                            second_server: StoreServer, token: str) -> None:
    urls = [server.url, second_server.url]
    for _ in range(5):
        job = client.create_job("rollout")
        client.claim_job(job.id, "worker")
        outcomes = _race(urls, token, lambda own, i, job_id=job.id: own.complete_job(
            job_id, {"by": i}), contenders=4)
        assert all(not isinstance(o, StoreError) for o in outcomes), outcomes
        final = client.get_job(job.id)
        assert final.state == "succeeded"
        assert {json.dumps(o.result) for o in outcomes} == {json.dumps(final.result)}


def test_the_async_client_speaks_the_same_api(server: StoreServer, token: str) -> None:
    import asyncio

    from interpretrt.store_api.client import AsyncStoreClient

    async def scenario() -> tuple[str, str, dict[str, Any] | None]:
        async with AsyncStoreClient(server.url, token) as store:
            job = await store.create_job("restructure", payload={"instructions": 2})
            await store.claim_job(job.id, "async-worker")
            done = await store.complete_job(job.id, {"structure_version": 1})
            try:
                await store.claim_job(job.id, "another")
            except Conflict as exc:
                return done.state, exc.code, done.result
            return done.state, "no conflict", done.result

    assert asyncio.run(scenario()) == ("succeeded", "job_finished", {"structure_version": 1})


def test_client_settings_come_from_the_environment(server: StoreServer, token: str,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("INTERPRET_STORE_URL", server.url)
    monkeypatch.setenv("INTERPRET_STORE_TOKEN", token)
    with StoreClient.from_settings() as store:
        assert store.health().status == "ok"
        assert isinstance(store.list_jobs(limit=1), list)


@pytest.mark.slow
def test_racing_creates_with_one_id_make_one_job(client: StoreClient, server: StoreServer,
                                                 second_server: StoreServer,
                                                 token: str) -> None:
    urls = [server.url, second_server.url]
    for _ in range(5):
        job_id = f"race-{uuid.uuid4()}"
        outcomes = _race(urls, token, lambda own, i, job_id=job_id: own.create_job(
            "evaluate", id=job_id, payload={"suite": "paper"}), contenders=4)
        assert all(not isinstance(o, StoreError) for o in outcomes), outcomes
        assert {(o.id, o.created_at) for o in outcomes} == {(job_id, outcomes[0].created_at)}


@pytest.mark.slow
def test_one_train_and_test_in_flight_per_participant(client: StoreClient, server: StoreServer,
                                                      second_server: StoreServer,
                                                      token: str) -> None:
    study = client.create_study(f"one-active-{uuid.uuid4().hex[:8]}")
    participant = client.create_participant(study.id)
    urls = [server.url, second_server.url]
    outcomes = _race(urls, token, lambda own, i: own.create_job(
        "train_and_test", id=f"tt-{uuid.uuid4().hex}", participant_id=participant.id),
        contenders=4)
    winners = [o for o in outcomes if not isinstance(o, StoreError)]
    losers = [o for o in outcomes if isinstance(o, StoreError)]
    assert len(winners) == 1, outcomes
    assert all(isinstance(o, Conflict) and o.code == "job_active" for o in losers), losers
    assert all(o.details == {"job_id": winners[0].id} for o in losers)
    # Other kinds, and other participants, are not held back by it.
    client.create_job("train", participant_id=participant.id)
    other = client.create_participant(study.id)
    client.create_job("train_and_test", participant_id=other.id)
    # Once the chain has finished, the participant can train again.
    client.claim_job(winners[0].id, "worker")
    client.complete_job(winners[0].id, {"policy_id": 1})
    again = client.create_job("train_and_test", participant_id=participant.id)
    assert again.state == "queued"
