"""Train-and-test through the real chain: the job's SSE events, polling, timings, history, and
the submission refused until the policy has been tested four times.

Runs a real worker (one Celery process on every queue), a real store and Redis, and the real
simulator for the test drives; training is cut to a few batches (INTERPRET_JOBS_TRAIN_BATCHES).
"""

from __future__ import annotations

import io
from collections.abc import Iterator

import httpx
import numpy as np
import pytest

from interpretrt.launcher.ports import free_port
from interpretrt.store_api.client import StoreClient
from tests.gateway.conftest import STORE_TOKEN, ParticipantFactory, System
from tests.gateway.payloads import valid_npz
from tests.gateway.sse import read_events
from tests.support.services import Service

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def trained(participants: ParticipantFactory, workers: Service,
            simulator: str) -> tuple[httpx.Client, dict[str, object], list[tuple[str, dict]]]:
    """An InterPReT participant with one finished train-and-test, and the events it streamed."""
    client = participants("interpret")
    refused = client.post("/train-and-test")
    assert refused.status_code == 409 and "demonstration" in refused.json()["error"]["message"]
    assert client.get("/strategy").json()["error"]["code"] == "no_policy"
    for text in ("stay in the middle of the road", "slow down before sharp turns"):
        assert client.post("/instructions", json={"text": text}).status_code == 201
    for seed in (1, 2):
        assert client.post("/demonstrations", content=valid_npz(80, seed)).status_code == 201
    submitted = client.post("/train-and-test")
    assert submitted.status_code == 202, submitted.text
    job = submitted.json()
    events = list(read_events(client, f"/jobs/{job['id']}/events"))
    return client, job, events


def test_sse_streams_snapshot_progress_and_end(trained: tuple) -> None:
    client, job, events = trained
    kinds = [kind for kind, _ in events]
    assert kinds[0] == "snapshot" and kinds[-1] == "end"
    assert "progress" in kinds
    final = events[-1][1]
    assert final["state"] == "succeeded", final
    assert {"restructure", "train", "rollout"} <= set(final["stage_timings"]), final
    assert all(seconds >= 0 for seconds in final["stage_timings"].values())
    stages = {data.get("stage") for kind, data in events if kind == "progress"}
    assert "train" in stages


def test_polling_agrees_and_history_has_the_entry(trained: tuple) -> None:
    client, job, events = trained
    polled = client.get(f"/jobs/{job['id']}").json()
    assert polled["state"] == "succeeded"
    assert polled["stage_timings"] == events[-1][1]["stage_timings"]
    history = client.get("/history").json()
    assert len(history) == 1 and history[0]["nominal_eas"] is not None
    # A stream opened after the end answers at once with the final row.
    late = list(read_events(client, f"/jobs/{job['id']}/events", timeout_s=10))
    assert [kind for kind, _ in late] == ["snapshot", "end"]


def test_the_test_drive_trajectory_revalidates_by_its_etag(trained: tuple) -> None:
    client, _, _ = trained
    rollout_id = client.get("/history").json()[0]["rollout_id"]
    path = f"/rollouts/{rollout_id}/trajectory"
    first = client.get(path)
    assert first.status_code == 200 and first.content[:2] == b"PK"
    assert first.headers["cache-control"] == "private, no-cache"
    etag = first.headers["etag"]
    assert etag.startswith(f'"r{rollout_id}-')
    again = client.get(path, headers={"If-None-Match": f'W/{etag}, "other"'})
    assert again.status_code == 304 and again.content == b""
    assert client.get(path, headers={"If-None-Match": '"other"'}).content == first.content


def test_strategy_shows_the_learned_constants(trained: tuple) -> None:
    client, _, _ = trained
    strategy = client.get("/strategy")
    assert strategy.status_code == 200, strategy.text
    body = strategy.json()
    assert body["instructions"] == ["stay in the middle of the road",
                                    "slow down before sharp turns"]
    assert body["summary"] and "{{" not in body["summary"], body["summary"]


def test_another_participant_cannot_see_the_job_or_policy(trained: tuple,
                                                          participants: ParticipantFactory) -> None:
    client, job, _ = trained
    policy_id = client.get("/me").json()["current_policy_id"]
    intruder = participants("interpret")
    for method, path, body in [("GET", f"/jobs/{job['id']}", None),
                               ("GET", f"/jobs/{job['id']}/events", None),
                               ("GET", f"/policies/{policy_id}", None),
                               ("POST", "/rollouts", {"policy_id": policy_id, "max_steps": 5}),
                               ("POST", "/submit", {"policy_id": policy_id})]:
        response = intruder.request(method, path, json=body)
        assert response.status_code == 404, (method, path, response.text)


def test_rollout_with_an_impossible_start_is_a_4xx(trained: tuple) -> None:
    client, _, _ = trained
    response = client.post("/rollouts", json={"start": {"tile": 100000}, "max_steps": 5})
    assert response.status_code == 422, response.text
    assert "tile" in response.json()["error"]["message"]


@pytest.fixture(scope="module")
def gateway_without_redis(system: System) -> Iterator[str]:
    """A second gateway on the same store whose Redis does not answer (port 1)."""
    process = system.gateway()
    process.port = free_port()
    process.url = f"http://127.0.0.1:{process.port}"
    process.log_path = system.tmp / "gateway-no-redis.log"
    process.env.update({"INTERPRET_GATEWAY_PORT": str(process.port),
                        "INTERPRET_GATEWAY_REDIS_URL": "redis://127.0.0.1:1/0"})
    with process:
        yield process.url


def test_a_submit_while_the_queue_is_down_is_a_503_and_leaves_nothing(
        participants: ParticipantFactory, gateway_without_redis: str, system: System) -> None:
    client = participants("baseline")
    assert client.post("/demonstrations", content=valid_npz(60, 3)).status_code == 201
    with httpx.Client(base_url=gateway_without_redis + "/api/v1",
                      headers={"Authorization": client.headers["Authorization"]}) as down:
        refused = down.post("/train-and-test", headers={"Idempotency-Key": "queue-down-1"})
    assert refused.status_code == 503, refused.text
    error = refused.json()["error"]
    assert error["code"] == "queue_unavailable" and "try again" in error["message"]
    with StoreClient(system.env["INTERPRET_STORE_URL"], STORE_TOKEN) as store:
        assert store.list_jobs(participant_id=client.participant_id) == []  # type: ignore[attr-defined]
    # The same key through a gateway whose queue answers starts the job, not a 409.
    again = client.post("/train-and-test", headers={"Idempotency-Key": "queue-down-1"})
    assert again.status_code == 202, again.text


def test_an_idempotency_key_returns_the_same_job(trained: tuple,
                                                 gateway_without_redis: str) -> None:
    # Near the end of the module: it trains once more (before the submission closes teaching).
    client, first, _ = trained
    headers = {"Idempotency-Key": "retry-0001"}
    one = client.post("/train-and-test", headers=headers)
    two = client.post("/train-and-test", headers=headers)
    assert one.status_code == two.status_code == 202, (one.text, two.text)
    assert one.json()["id"] == two.json()["id"] != first["id"]
    other = client.post("/train-and-test")  # a new key-less request while it runs
    assert other.status_code == 409 and other.json()["error"]["code"] == "job_active"
    assert client.post("/train-and-test", headers={"Idempotency-Key": "bad key!"}) \
        .status_code == 422
    # Followed through a gateway that cannot reach Redis: the stream reads the store's row.
    with httpx.Client(base_url=gateway_without_redis + "/api/v1",
                      headers={"Authorization": client.headers["Authorization"]}) as polling:
        events = list(read_events(polling, f"/jobs/{one.json()['id']}/events"))
    assert events[0][0] == "snapshot" and events[-1][0] == "end"
    assert events[-1][1]["state"] == "succeeded", events[-1]
    # Whatever changes the row showed in between came from the store (a short job shows none).
    assert all(data["from"] == "store" for kind, data in events if kind == "progress"), events


def test_submit_is_refused_until_four_tests_then_final(trained: tuple) -> None:
    # Last in the module: after it, the participant can no longer teach.
    client, _, _ = trained
    me = client.get("/me").json()
    # The drive after each train-and-test counts (the module trained twice).
    assert me["tested_count"] == 2
    for expected in (3, 4):
        refused = client.post("/submit")
        assert refused.status_code == 409, refused.text
        assert "test" in refused.json()["error"]["message"]
        drive = client.post("/rollouts", json={"start": {"tile": 10, "speed": 0.0},
                                               "max_steps": 60})
        assert drive.status_code == 201, drive.text
        assert drive.json()["tested_count"] == expected
        assert drive.json()["metrics"]["steps"] <= 60
    accepted = client.post("/submit")
    assert accepted.status_code == 200, accepted.text
    body = accepted.json()
    assert body["tested_count"] == 4 and body["stage"] == "done"  # a study without protocol
    assert body["label"].startswith(f"Trial {body['trial']}, average speed ")
    # Submitting is final: every teaching route refuses now, and nothing is half-done.
    for method, path, payload in (("POST", "/train-and-test", None),
                                  ("POST", "/instructions", {"text": "go faster"}),
                                  ("POST", "/rollouts", {"max_steps": 5})):
        refused = client.request(method, path, json=payload)
        assert refused.status_code == 409, (path, refused.text)
        assert refused.json()["error"]["code"] == "teaching_closed", refused.text
    assert client.get("/me").json()["tested_count"] == 4


def test_rollouts_are_listed_with_their_trajectories(trained: tuple,
                                                     participants: ParticipantFactory) -> None:
    client, _, _ = trained
    rollouts = client.get("/rollouts").json()
    purposes = [item["purpose"] for item in rollouts]
    assert purposes[0] == "train_and_test" and purposes.count("test") >= 2
    test_drive = next(item for item in rollouts if item["purpose"] == "test")
    npz = client.get(f"/rollouts/{test_drive['id']}/trajectory")
    assert npz.status_code == 200
    with np.load(io.BytesIO(npz.content), allow_pickle=False) as arrays:
        assert arrays["actions"].shape[1] == 3
        assert len(arrays["x"]) == test_drive["metrics"]["steps"]
    assert participants("interpret").get(f"/rollouts/{test_drive['id']}/trajectory") \
        .status_code == 404
