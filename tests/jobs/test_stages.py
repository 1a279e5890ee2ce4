"""The claim / run / complete-or-fail frame and the reconciler, in this process, against the
real store and a real Redis (no workers: messages that are sent stay in the queue)."""

from __future__ import annotations

import io
import json
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np
import pytest

from interpretrt.jobs import chain, dispatch, queues, stages
from interpretrt.jobs.broker_inspection import jobs_in_broker
from interpretrt.jobs.context import JobContext
from interpretrt.jobs.reconciler import reconcile_once
from interpretrt.jobs.stages import StageFailed, StageRun, run_stage
from interpretrt.jobs.store_client import JobStoreClient
from interpretrt.jobs.sweep import LostJobs
from interpretrt.store_api import schemas as s
from interpretrt.store_api.errors import Conflict
from interpretrt.trainer import testing_stage
from tests.jobs.participants import enrol
from tests.store import payloads


@pytest.fixture(scope="module")
def study_id(context: JobContext) -> int:
    return context.store.create_study("stage frame tests").id


def _train_child(context: JobContext, study_id: int, seed: int) -> tuple[str, str]:
    participant = enrol(context, study_id, "baseline", seed)
    parent = dispatch.submit_train_and_test(context, participant.id)
    return parent.id, chain.child_id(parent.id, "train")


def _never(run: StageRun) -> dict[str, Any]:
    raise AssertionError("the stage must not run")


def test_a_finished_job_returns_at_once(context: JobContext, study_id: int) -> None:
    _, child_id = _train_child(context, study_id, 1)
    calls = []

    def stage(run: StageRun) -> dict[str, Any]:
        calls.append(run.job.attempts)
        return {"answer": 42}

    assert run_stage(context, child_id, stage) == {"answer": 42, "seconds": pytest.approx(0, abs=5)}
    assert run_stage(context, child_id, _never) is None
    job = context.store.get_job(child_id)
    assert (job.state, job.attempts, calls) == ("succeeded", 1, [1])


def test_a_job_under_a_live_lease_is_not_run_twice(context: JobContext, study_id: int) -> None:
    _, child_id = _train_child(context, study_id, 2)
    context.store.claim_job(child_id, worker="someone-else")
    assert run_stage(context, child_id, _never) is None
    assert context.store.get_job(child_id).worker == "someone-else"


def test_a_stage_failure_fails_the_chain_with_its_sentence(context: JobContext,
                                                           study_id: int) -> None:
    parent_id, child_id = _train_child(context, study_id, 3)

    def stage(run: StageRun) -> dict[str, Any]:
        run.report(0.5, message="half way")
        raise StageFailed("no demonstrations are marked used")

    assert run_stage(context, child_id, stage) is None
    child, parent = context.store.get_job(child_id), context.store.get_job(parent_id)
    assert (child.state, parent.state) == ("failed", "failed")
    assert parent.error == "train stage failed: no demonstrations are marked used"


def test_an_unexpected_error_puts_the_job_back_on_its_queue(context: JobContext,
                                                            study_id: int) -> None:
    _, child_id = _train_child(context, study_id, 4)
    context.redis.flushdb()  # forget the first message: only the retry's may be there

    def stage(run: StageRun) -> dict[str, Any]:
        raise ConnectionError("the simulator went away")

    assert run_stage(context, child_id, stage) is None
    job = context.store.get_job(child_id)
    assert (job.state, job.attempts) == ("queued", 1)
    assert "ConnectionError: the simulator went away" in (job.error or "")
    assert child_id in jobs_in_broker(context.redis, context.settings.key_prefix)


def test_the_reconciler_gives_up_on_a_job_that_keeps_dying(context: JobContext,
                                                           study_id: int) -> None:
    participant = enrol(context, study_id, "baseline", 5)
    job = context.store.create_job(queues.KIND_EVALUATE, id=dispatch.new_job_id(),
                                   participant_id=participant.id, payload={"policy_id": 1},
                                   lease_seconds=0.5, max_attempts=1)
    context.store.claim_job(job.id, worker="a-worker-that-dies")
    time.sleep(1.2)  # the lease runs out: nobody renews it
    report = reconcile_once(context)
    assert report.actions[job.id] == f"gave up on {job.id}"
    failed = context.store.get_job(job.id)
    assert failed.state == "failed" and "gave up after 1 attempts" in (failed.error or "")


def test_a_stale_job_with_attempts_left_is_sent_again(context: JobContext,
                                                      study_id: int) -> None:
    participant = enrol(context, study_id, "baseline", 6)
    job = context.store.create_job(queues.KIND_EVALUATE, id=dispatch.new_job_id(),
                                   participant_id=participant.id, payload={"policy_id": 1},
                                   lease_seconds=0.5, max_attempts=3)
    context.store.claim_job(job.id, worker="a-worker-that-dies")
    context.redis.flushdb()
    time.sleep(1.2)
    report = reconcile_once(context)
    assert report.actions[job.id] == f"re-sent stale {job.id}"
    assert job.id in jobs_in_broker(context.redis, context.settings.key_prefix)


def _copies(context: JobContext, job_ids: set[str]) -> dict[str, int]:
    """How many messages of each job wait in the queues (no worker consumes them here)."""
    counts = dict.fromkeys(job_ids, 0)
    for queue in queues.QUEUES:
        for raw in context.redis.lrange(f"{context.settings.key_prefix}{queue}", 0, -1):
            job_id = json.loads(raw)["headers"].get(queues.JOB_HEADER)
            if job_id in counts:
                counts[job_id] += 1
    return counts


def test_the_reconciler_sends_each_lost_job_once(context: JobContext, study_id: int) -> None:
    participant = enrol(context, study_id, "baseline", 10)
    assert isinstance(context.store, JobStoreClient)
    silent, unsent = [], []
    for _ in range(10):  # claimed by workers that died: a long lease, a short heartbeat window
        job = context.store.create_job(queues.KIND_EVALUATE, id=dispatch.new_job_id(),
                                       participant_id=participant.id, payload={"policy_id": 1},
                                       lease_seconds=600, max_attempts=5)
        context.store.claim_job(job.id, worker="a-worker-that-dies", heartbeat_s=0.3)
        silent.append(job.id)
    for _ in range(5):  # stored, but their message never reached Redis
        unsent.append(context.store.create_job(
            queues.KIND_EVALUATE, id=dispatch.new_job_id(), participant_id=participant.id,
            payload={"policy_id": 1}).id)
    chains = [_train_child(context, study_id, 20 + n) for n in range(3)]
    for _, child_id in chains:  # the train child of a chain, claimed by a worker that died
        context.store.claim_job(child_id, worker="a-worker-that-dies", heartbeat_s=0.3)
    watched = {*silent, *unsent, *(child for _, child in chains)}
    context.redis.flushdb()
    time.sleep(context.settings.queued_grace_s + 0.5)
    lost_jobs = LostJobs(confirm_s=1.0)

    first = reconcile_once(context, lost_jobs)
    assert first.actions[silent[0]] == f"waiting for {silent[0]}"  # not confirmed yet
    assert first.actions[unsent[0]] == f"re-sent {unsent[0]}"
    for _ in range(5):  # passes as often as a busy reconciler makes them, no worker consuming
        time.sleep(1.1)
        reconcile_once(context, lost_jobs)
    assert _copies(context, watched) == dict.fromkeys(watched, 1)
    for job_id in silent:
        job = context.store.get_job(job_id)
        assert (job.state, job.resends, job.attempts) == ("queued", 1, 1)


# --- result writes: one row per key, none from a lost claim --------------------------------


def _fake_trajectory() -> bytes:
    buffer = io.BytesIO()
    np.savez_compressed(buffer, x=np.zeros(3), y=np.zeros(3))
    return buffer.getvalue()


def _policy(context: JobContext, participant_id: int) -> s.Policy:
    return context.store.create_policy(participant_id, {"kind": "mlp"}, payloads.weights())


def _test_job(context: JobContext, participant_id: int, policy_id: int,
              lease_seconds: float = 30.0) -> s.Job:
    return context.store.create_job("rollout", id=dispatch.new_job_id(),
                                    participant_id=participant_id,
                                    payload={"policy_id": policy_id, "track_seed": 3},
                                    lease_seconds=lease_seconds)


def test_a_stage_that_writes_twice_gets_one_row(context: JobContext, study_id: int) -> None:
    _, child_id = _train_child(context, study_id, 7)

    def stage(run: StageRun) -> dict[str, Any]:
        meta = s.PolicyCreate(kind="mlp", job_id=run.job.id, attempt=run.attempt)
        with run.writing():
            first = run.store.create_policy(run.participant_id, meta, payloads.weights())
            second = run.store.create_policy(run.participant_id, meta, payloads.weights(value=0.1))
        return {"ids": [first.id, second.id]}

    result = run_stage(context, child_id, stage)
    assert result is not None and result["ids"][0] == result["ids"][1]
    participant_id = context.store.get_job(child_id).participant_id
    assert participant_id is not None
    assert [p.job_id for p in context.store.list_policies(participant_id)] == [child_id]


def test_a_test_stage_that_drives_twice_stores_one_rollout(context: JobContext, study_id: int,
                                                           monkeypatch: pytest.MonkeyPatch) -> None:
    participant = enrol(context, study_id, "baseline", 8)
    policy = _policy(context, participant.id)
    job = _test_job(context, participant.id, policy.id)
    monkeypatch.setattr(testing_stage, "nominal_drive",
                        lambda *args: ({"eas": 12.5}, _fake_trajectory()))
    claimed = context.store.claim_job(job.id, worker="worker-a")
    run = StageRun(context, claimed, None, "rollout")
    # the stage's own look-up misses in both (a check-then-write race within one claim)
    first, second = testing_stage._drive(run, policy), testing_stage._drive(run, policy)
    assert first == second
    assert [r.id for r in context.store.list_rollouts(policy.id)] == [first.id]
    assert context.store.get_participant(participant.id).tested_count == 1


def test_a_worker_whose_claim_was_taken_over_stores_nothing(
        context: JobContext, study_id: int, monkeypatch: pytest.MonkeyPatch) -> None:
    participant = enrol(context, study_id, "baseline", 9)
    policy = _policy(context, participant.id)
    job = _test_job(context, participant.id, policy.id, lease_seconds=0.5)
    taken_over: list[s.Job] = []

    def stalled_drive(*args: Any) -> tuple[dict[str, Any], bytes]:
        time.sleep(1.0)  # frozen past the lease (no heartbeat gets through either)
        taken_over.append(context.store.claim_job(job.id, worker="worker-b"))
        return {"eas": 99.0}, _fake_trajectory()

    @contextmanager
    def frozen_heartbeat(run: StageRun, lease_s: float) -> Iterator[None]:
        yield

    refusals: list[str] = []
    create_rollout = context.store.create_rollout

    def watched_create_rollout(*args: Any, **kwargs: Any) -> s.Rollout:
        try:
            return create_rollout(*args, **kwargs)
        except Conflict as exc:
            refusals.append(exc.code)
            raise

    monkeypatch.setattr(testing_stage, "nominal_drive", stalled_drive)
    monkeypatch.setattr(stages, "heartbeats", frozen_heartbeat)
    monkeypatch.setattr(context.store, "create_rollout", watched_create_rollout)
    assert run_stage(context, job.id, testing_stage.run_test_drive) is None  # stops quietly
    assert refusals == ["claim_lost"]  # the store refused the write itself
    assert context.store.list_rollouts(policy.id) == []
    assert context.store.history(participant.id) == []
    current = context.store.get_job(job.id)
    assert (current.state, current.attempts, current.worker) == ("running", 2, "worker-b")

    # the attempt that took over writes the one rollout and the one history entry
    monkeypatch.setattr(testing_stage, "nominal_drive",
                        lambda *args: ({"eas": 21.0}, _fake_trajectory()))
    result = testing_stage.run_test_drive(StageRun(context, taken_over[0], None, "rollout"))
    assert [r.id for r in context.store.list_rollouts(policy.id)] == [result["rollout_id"]]
    assert [h.id for h in context.store.history(participant.id)] == [result["history_id"]]
    assert context.store.get_participant(participant.id).tested_count == 1
