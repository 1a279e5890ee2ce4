"""A worker's store calls during a store outage: which are tried again, against a real store that
is stopped and started again, and against a peer that takes a request and dies without answering
(what a store killed mid-request looks like from the worker)."""

from __future__ import annotations

import json
import signal
import socket
import threading
from collections.abc import Iterator
from contextlib import contextmanager

import pytest

from interpretrt.jobs.store_client import JobStoreClient
from interpretrt.jobs.store_retry import Backoff, never_repeated, replay_reason
from interpretrt.store_api import schemas as s
from interpretrt.store_api.errors import Unavailable
from tests.jobs.system_under_test import System
from tests.store import payloads


def test_the_writes_a_stage_makes_are_named_safe_to_repeat() -> None:
    keyed = {"data": {"meta": json.dumps({"kind": "mlp", "job_id": "j-train"})}}
    unkeyed = {"data": {"meta": json.dumps({"kind": "mlp"})}}
    assert replay_reason("GET", "/jobs/j1", {}) == "a read"
    assert "one policy per job_id" in str(replay_reason("POST", "/participants/3/policies", keyed))
    assert replay_reason("POST", "/participants/3/policies", unkeyed) is None
    assert replay_reason("POST", "/policies/4/rollouts", keyed) is not None
    assert replay_reason("POST", "/participants/3/history", {}) is not None
    assert replay_reason("PATCH", "/policies/4", {}) is not None
    assert replay_reason("POST", "/jobs/j1/complete", {}) is not None
    assert replay_reason("POST", "/jobs", {"json": {"kind": "train", "id": "j1"}}) is not None
    assert replay_reason("POST", "/jobs", {"json": {"kind": "train"}}) is None
    for method, path in (("POST", "/jobs/j1/claim"), ("POST", "/jobs/j1/requeue"),
                         ("PUT", "/participants/3/agent/structure"),
                         ("POST", "/policies/4/evaluations"), ("DELETE", "/instructions/2")):
        assert replay_reason(method, path, {}) is None, path
    assert never_repeated("POST", "/jobs/j1/progress")
    assert not never_repeated("POST", "/jobs/j1/complete")


def test_backoff_doubles_from_its_first_wait_to_its_cap_within_its_budget() -> None:
    now = [0.0]
    waits = []
    for wait in Backoff(0.2, 5.0, 30.0, jitter=0.0).waits(clock=lambda: now[0]):
        waits.append(round(wait, 3))
        now[0] += wait
    assert waits[:6] == [0.2, 0.4, 0.8, 1.6, 3.2, 5.0]
    assert set(waits[6:-1]) == {5.0} and sum(waits) == pytest.approx(30.0)


# --- a store that is gone and comes back -----------------------------------------------------


def _client(system: System, total_s: float = 60.0) -> tuple[JobStoreClient, list[float]]:
    slept: list[float] = []

    def sleep(seconds: float) -> None:
        slept.append(seconds)
        threading.Event().wait(seconds)

    return JobStoreClient(system.store_url, "dev-store-token",
                          backoff=Backoff(0.2, 1.0, total_s), sleep=sleep), slept


@contextmanager
def _store_down(system: System, seconds: float) -> Iterator[None]:
    """Kill the store now and start it again (same port, same database) `seconds` later."""
    assert system.store_proc is not None
    system.store_proc.kill_group(signal.SIGKILL)
    system.store_proc.process.wait(10)
    restart = threading.Timer(seconds, system.start_store)
    restart.start()
    try:
        yield
    finally:
        restart.join(120)


def test_calls_wait_for_a_restarting_store(system: System) -> None:
    client, slept = _client(system)
    job = client.create_job("train", id="retry-while-down", lease_seconds=60)
    with _store_down(system, 2.0):
        claimed = client.claim_job(job.id, "worker-a", heartbeat_s=30)  # unsent: safe to retry
    assert (claimed.state, claimed.attempts) == ("running", 1)
    assert slept, "the claim should have waited for the store"
    with _store_down(system, 2.0):
        done = client.complete_job(job.id, {"ok": True})
    assert done.state == "succeeded"
    client.close()


def test_a_progress_report_is_not_retried(system: System) -> None:
    client, slept = _client(system)
    job = client.create_job("train", id="progress-while-down")
    client.claim_job(job.id, "worker-a")
    with _store_down(system, 1.0), pytest.raises(Unavailable):
        client.report_progress(job.id, 0.5, attempt=1)
    assert slept == []
    client.close()


def test_a_client_without_backoff_fails_at_once(system: System) -> None:
    client = JobStoreClient(system.store_url, "dev-store-token")
    with _store_down(system, 1.0), pytest.raises(Unavailable):
        client.get_job("anything")
    client.close()


# --- a store that dies mid-request ---------------------------------------------------------


class DyingPeer:
    """Accepts connections, reads one request from each and closes without answering."""

    def __init__(self) -> None:
        self.socket = socket.create_server(("127.0.0.1", 0))
        self.port = self.socket.getsockname()[1]
        self.requests: list[bytes] = []
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        while True:
            try:
                connection, _ = self.socket.accept()
            except OSError:
                return
            with connection:
                data = connection.recv(65536)
                if data:
                    self.requests.append(data.split(b"\r\n", 1)[0])

    def close(self) -> None:
        self.socket.close()


@pytest.fixture
def peer() -> Iterator[DyingPeer]:
    dying = DyingPeer()
    yield dying
    dying.close()


def _dying_client(peer: DyingPeer) -> JobStoreClient:
    return JobStoreClient(f"http://127.0.0.1:{peer.port}", "token",
                          backoff=Backoff(0.05, 0.1, 0.6))


def test_a_keyed_write_is_repeated_after_an_unanswered_try(peer: DyingPeer) -> None:
    client = _dying_client(peer)
    meta = s.PolicyCreate(kind="mlp", job_id="job-train", attempt=1)
    with pytest.raises(Unavailable):
        client.create_policy(3, meta, payloads.weights())
    assert len(peer.requests) > 1
    assert set(peer.requests) == {b"POST /participants/3/policies HTTP/1.1"}


@pytest.mark.parametrize("call", ["claim", "unkeyed policy", "structure", "requeue"])
def test_a_write_that_is_not_idempotent_is_sent_once(peer: DyingPeer, call: str) -> None:
    client = _dying_client(peer)
    with pytest.raises(Unavailable):
        if call == "claim":
            client.claim_job("job-1", "worker-a", heartbeat_s=6)
        elif call == "unkeyed policy":
            client.create_policy(3, s.PolicyCreate(kind="mlp"), payloads.weights())
        elif call == "structure":
            client.set_structure(3, {"code": "x = 1"}, job_id="job-1")
        else:
            client.requeue_job("job-1")
    assert len(peer.requests) == 1, peer.requests
