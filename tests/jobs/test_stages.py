"""The claim / run / complete-or-fail frame and the reconciler, in this process, against the
real store and a real Redis (no workers: messages that are sent stay in the queue)."""

from __future__ import annotations

import time
from typing import Any

import pytest

from interpretrt.jobs import chain, dispatch, queues
from interpretrt.jobs.broker_inspection import jobs_in_broker
from interpretrt.jobs.context import JobContext
from interpretrt.jobs.reconciler import reconcile_once
from interpretrt.jobs.stages import StageFailed, StageRun, run_stage
from tests.jobs.participants import enrol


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
