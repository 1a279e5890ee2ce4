"""The reconciler's rules, on their own: which jobs a pass sends again, and when a job the store
lists as lost is confirmed lost (no Redis, no store: the facts are handed in)."""

from __future__ import annotations

from datetime import UTC, datetime, timedelta
from typing import Any

from interpretrt.jobs.broker_inspection import BrokerView
from interpretrt.jobs.sweep import LostJobs, Sweep
from interpretrt.store_api import schemas as s

NOW = datetime(2026, 12, 18, 12, 0, tzinfo=UTC)


def _job(job_id: str, state: str = "queued", *, queued_s_ago: float = 0.0, attempts: int = 0,
         lease_left_s: float | None = None) -> s.Job:
    fields: dict[str, Any] = {
        "id": job_id, "kind": "train", "state": state, "participant_id": None,
        "parent_id": None, "payload": {}, "result": None, "error": None, "retryable": False,
        "progress": 0.0, "stage": None, "message": None, "stage_timings": {},
        "attempts": attempts, "max_attempts": 5, "lease_seconds": 120.0, "worker": None,
        "deadline": None if lease_left_s is None else datetime.now(UTC)
        + timedelta(seconds=lease_left_s),
        "resends": 0, "created_at": NOW, "started_at": None, "finished_at": None,
        "queued_at": datetime.now(UTC) - timedelta(seconds=queued_s_ago)}
    return s.Job.model_validate(fields)


class Clock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def test_a_queued_job_is_sent_again_only_past_its_grace_and_without_a_live_message() -> None:
    now = 5000.0
    broker = BrokerView(waiting=frozenset({"waiting"}),
                        delivered={"fresh": now - 1.0, "abandoned": now - 31.0})
    sweep = Sweep(30.0, broker=broker, now=now)
    assert not sweep.resend_queued(_job("young", queued_s_ago=5))
    assert sweep.resend_queued(_job("no-message", queued_s_ago=40))
    assert not sweep.resend_queued(_job("waiting", queued_s_ago=40))  # behind a busy queue
    assert not sweep.resend_queued(_job("fresh", queued_s_ago=40))    # being claimed now
    # delivered 31 s ago and still not claimed: its worker died between receiving and claiming
    assert sweep.resend_queued(_job("abandoned", queued_s_ago=40))
    assert not sweep.resend_queued(_job("no-message", "running", queued_s_ago=40))


def test_without_a_broker_view_every_queued_job_past_its_grace_is_sent() -> None:
    sweep = Sweep(0.0)
    assert sweep.resend_queued(_job("any"))
    assert not sweep.resend_running(_job("any", "running"))


def test_a_job_past_its_heartbeat_window_is_confirmed_by_a_later_pass() -> None:
    clock = Clock()
    lost = LostJobs(confirm_s=4.0, clock=clock)
    silent = _job("silent", "running", attempts=1, lease_left_s=100)
    assert lost.confirm([silent]) == frozenset()  # first sighting: its worker may only be cut off
    assert lost.unconfirmed
    clock.now += 2.0
    assert lost.confirm([silent]) == frozenset()
    clock.now += 2.5
    assert lost.confirm([silent]) == {"silent"}
    assert not lost.unconfirmed


def test_a_worker_that_beats_again_is_forgotten() -> None:
    clock = Clock()
    lost = LostJobs(confirm_s=4.0, clock=clock)
    silent = _job("silent", "running", attempts=1, lease_left_s=100)
    lost.confirm([silent])
    clock.now += 3.0
    assert lost.confirm([]) == frozenset()  # it beat: no longer listed
    clock.now += 3.0
    assert lost.confirm([silent]) == frozenset()  # silent again: a new first sighting


def test_a_new_attempt_starts_its_own_confirmation() -> None:
    clock = Clock()
    lost = LostJobs(confirm_s=4.0, clock=clock)
    lost.confirm([_job("job", "running", attempts=1, lease_left_s=100)])
    clock.now += 5.0
    assert lost.confirm([_job("job", "running", attempts=2, lease_left_s=100)]) == frozenset()


def test_a_job_past_its_lease_is_taken_back_at_once() -> None:
    lost = LostJobs(confirm_s=4.0, clock=Clock())
    assert lost.confirm([_job("old", "running", attempts=1, lease_left_s=-1)]) == {"old"}
