"""Real Celery workers (two per queue) on a private Redis, against the real store process.

The module's workers stay up across its tests; the tests run in file order, and the ones that
kill or stop workers restore them before they end.
"""

from __future__ import annotations

import json
import signal
import threading
import time
from collections.abc import Iterator

import pytest

from interpretrt.jobs import chain, dispatch, queues
from interpretrt.jobs.broker_inspection import jobs_in_broker
from interpretrt.jobs.context import JobContext
from interpretrt.jobs.events import job_channel
from interpretrt.jobs.reconciler import reconcile_once, run_loop
from tests.jobs.participants import enrol, wait_finished
from tests.jobs.system_under_test import System
from tests.support.services import wait_for

pytestmark = pytest.mark.slow

N_CONCURRENT = 8
NODES = {queue: [f"{queue}{n}" for n in (1, 2)] for queue in queues.QUEUES}


@pytest.fixture(scope="module")
def workers(system: System) -> Iterator[System]:
    for queue, nodes in NODES.items():
        for node in nodes:
            system.start_worker(queue, node)
    system.wait_workers_ready([node for nodes in NODES.values() for node in nodes])
    yield system


@pytest.fixture(scope="module")
def study_id(context: JobContext) -> int:
    return context.store.create_study("job-system tests").id


@pytest.fixture
def reconciler(context: JobContext) -> Iterator[None]:
    stop = threading.Event()
    thread = threading.Thread(target=run_loop, args=(context, stop, 0.5), daemon=True)
    thread.start()
    yield
    stop.set()
    thread.join(10)


def _check_exactly_once(context: JobContext, participant_id: int, job_id: str) -> None:
    """One policy, one test rollout and one history entry, all of this participant's job."""
    policies = context.store.list_policies(participant_id)
    assert [p.job_id for p in policies] == [chain.child_id(job_id, "train")]
    history = context.store.history(participant_id)
    assert [(h.participant_id, h.policy_id) for h in history] == [(participant_id,
                                                                    policies[0].id)]
    rollouts = context.store.list_rollouts(policies[0].id)
    assert [r.participant_id for r in rollouts] == [participant_id]
    assert history[0].rollout_id == rollouts[0].id


def test_participants_train_at_once_through_dispatch(workers: System, context: JobContext,
                                                    study_id: int) -> None:
    # Twenty at once go through the gateway in test_rest_stack.py; here the dispatch API alone.
    participants = [enrol(context, study_id, "interpret" if n % 2 else "baseline", n)
                    for n in range(N_CONCURRENT)]
    jobs = [dispatch.submit_train_and_test(context, p.id) for p in participants]
    finished = wait_finished(context, [job.id for job in jobs], timeout_s=240)
    assert [job.state for job in finished] == ["succeeded"] * N_CONCURRENT, \
        [j.error for j in finished]
    for participant, job in zip(participants, finished, strict=True):
        assert job.participant_id == participant.id
        _check_exactly_once(context, participant.id, job.id)
        assert job.result is not None and job.result["history_id"] > 0
        structured = participant.condition == "interpret"
        assert job.payload["steps"] == (["restructure"] if structured else []) + ["train",
                                                                                  "test"]
        assert set(job.stage_timings) >= {"train", "test"}
    trainings = [context.store.get_job(chain.child_id(job.id, "train")) for job in finished]
    workers_used = {training.worker for training in trainings}
    assert len(workers_used) == 2, "both train workers should have taken jobs"
    # the workers' sandbox children train on the compiled step (structures and the MLP alike)
    assert {training.result["step_mode"] for training in trainings} == {"compiled"}, \
        [training.result.get("step_note") for training in trainings]


def test_progress_is_published_per_job_and_kept_in_the_store(workers: System,
                                                             context: JobContext,
                                                             study_id: int) -> None:
    participant = enrol(context, study_id, "interpret", 100)
    job_id = dispatch.new_job_id()
    pubsub = context.redis.pubsub()
    pubsub.subscribe(job_channel(context.settings.key_prefix, job_id))
    dispatch.submit_train_and_test(context, participant.id, job_id=job_id)
    events = []
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline:
        message = pubsub.get_message(timeout=1.0)
        if message and message["type"] == "message":
            events.append(json.loads(message["data"]))
            if events[-1].get("state") in ("succeeded", "failed"):
                break
    pubsub.close()
    assert events[-1]["state"] == "succeeded"
    stages = [event["stage"] for event in events if event.get("state") == "running"]
    assert stages[0] == "restructure" and "train" in stages and stages[-1] == "history"
    losses = [event["loss"] for event in events if event.get("loss") is not None]
    assert losses, "training events should carry the loss"
    fractions = [event["fraction"] for event in events if event.get("state") == "running"]
    assert fractions == sorted(fractions) and 0.0 <= fractions[0] < fractions[-1] <= 1.0
    job = context.store.get_job(job_id)
    assert job.progress == 1.0 or job.state == "succeeded"
    assert {"restructure", "train", "rollout", "history"} <= set(job.stage_timings)


def test_unchanged_instructions_skip_the_restructure(workers: System, context: JobContext,
                                                    study_id: int) -> None:
    participant = enrol(context, study_id, "interpret", 200)
    first = dispatch.submit_train_and_test(context, participant.id)
    wait_finished(context, [first.id], 90)
    again = dispatch.submit_train_and_test(context, participant.id)
    assert again.payload["steps"] == ["train", "test"]
    (done,) = wait_finished(context, [again.id], 90)
    assert done.state == "succeeded"
    context.store.add_instruction(participant.id, "brake hard on sharp corners")
    third = dispatch.submit_train_and_test(context, participant.id)
    assert third.payload["steps"] == ["restructure", "train", "test"]
    wait_finished(context, [third.id], 90)
    assert len(context.store.history(participant.id)) == 3


def test_a_second_train_and_test_while_one_runs_is_refused(workers: System, context: JobContext,
                                                          study_id: int) -> None:
    participant = enrol(context, study_id, "baseline", 300)
    job = dispatch.submit_train_and_test(context, participant.id)
    with pytest.raises(dispatch.JobAlreadyActive, match=job.id):
        dispatch.submit_train_and_test(context, participant.id)
    assert dispatch.submit_train_and_test(context, participant.id, job_id=job.id).id == job.id
    wait_finished(context, [job.id], 90)


def test_redelivered_messages_do_not_duplicate_results(workers: System, context: JobContext,
                                                       study_id: int) -> None:
    participant = enrol(context, study_id, "interpret", 400)
    job = dispatch.submit_train_and_test(context, participant.id)
    wait_finished(context, [job.id], 90)
    children = [context.store.get_job(chain.child_id(job.id, step))
                for step in job.payload["steps"]]
    for child in children:  # every stage's message delivered again, twice
        chain.send(context, child)
        chain.send(context, child)
    wait_for(lambda: not jobs_in_broker(context.redis, context.settings.key_prefix), 30,
             "the copies to be consumed")
    _check_exactly_once(context, participant.id, job.id)
    for child in children:
        again = context.store.get_job(child.id)
        assert (again.state, again.attempts) == ("succeeded", child.attempts)
    assert context.store.get_agent(participant.id).structure_version == 1


def test_an_evaluation_job_stores_the_suite_results(workers: System, context: JobContext,
                                                    study_id: int) -> None:
    participant = enrol(context, study_id, "baseline", 450)
    first = dispatch.submit_train_and_test(context, participant.id)
    (trained,) = wait_finished(context, [first.id], 90)
    policy_id = trained.result["policy_id"]
    job = dispatch.submit_evaluation(context, participant.id, policy_id, profile="quick")
    (done,) = wait_finished(context, [job.id], 240)
    assert done.state == "succeeded", done.error
    (evaluation,) = context.store.list_evaluations(policy_id)
    assert evaluation.id == done.result["evaluation_id"] and evaluation.job_id == job.id
    assert {"nominal", "unseen", "edge"} <= set(evaluation.summary)
    assert len(evaluation.results) == sum(row["n"] for row in evaluation.summary.values())


def test_sigkill_of_a_trainer_mid_job_still_completes_once(workers: System, context: JobContext,
                                                          study_id: int,
                                                          reconciler: None) -> None:
    participant = enrol(context, study_id, "baseline", 500)
    job = dispatch.submit_train_and_test(context, participant.id, n_batches=3000)
    train_id = chain.child_id(job.id, "train")

    def training() -> bool:
        child = context.store.get_job(train_id)
        return child.state == "running" and child.progress > 0.02

    wait_for(training, 90, "the train stage to be under way")
    holder = context.store.get_job(train_id).worker
    assert holder is not None
    pid = int(holder.rsplit(":", 1)[1])
    node = next(node for node in NODES[queues.TRAIN] if workers.workers[node].process.pid == pid)
    workers.workers[node].kill_group(signal.SIGKILL)
    workers.workers[node].process.wait(10)
    workers.start_worker(queues.TRAIN, node)
    (done,) = wait_finished(context, [job.id], 180)
    assert done.state == "succeeded", done.error
    child = context.store.get_job(train_id)
    assert child.attempts == 2 and child.worker != holder
    _check_exactly_once(context, participant.id, job.id)
    workers.wait_workers_ready(NODES[queues.TRAIN])


def test_reconciler_resends_a_job_whose_message_redis_lost(workers: System, context: JobContext,
                                                          study_id: int) -> None:
    for node in NODES[queues.TRAIN]:  # nobody consumes the train queue for a while
        workers.workers[node].stop()
    participant = enrol(context, study_id, "baseline", 600)
    job = dispatch.submit_train_and_test(context, participant.id)
    train_id = chain.child_id(job.id, "train")
    assert train_id in jobs_in_broker(context.redis, context.settings.key_prefix)
    context.redis.flushdb()
    assert not jobs_in_broker(context.redis, context.settings.key_prefix)
    for node in NODES[queues.TRAIN]:
        workers.start_worker(queues.TRAIN, node)
    workers.wait_workers_ready(NODES[queues.TRAIN])
    time.sleep(context.settings.queued_grace_s + 0.5)
    assert context.store.get_job(train_id).state == "queued"  # lost: nobody will run it
    report = reconcile_once(context)
    assert report.actions[job.id] == f"re-sent {train_id}"
    (done,) = wait_finished(context, [job.id], 120)
    assert done.state == "succeeded", done.error
    _check_exactly_once(context, participant.id, job.id)


def test_jobs_survive_a_redis_restart(workers: System, context: JobContext, study_id: int,
                                      reconciler: None) -> None:
    for node in NODES[queues.TRAIN]:  # the messages wait in Redis when it goes down
        workers.workers[node].stop()
    participants = [enrol(context, study_id, "baseline", 700 + n) for n in range(3)]
    jobs = [dispatch.submit_train_and_test(context, p.id) for p in participants]
    assert workers.redis_proc is not None
    workers.redis_proc.kill_group(signal.SIGKILL)  # no persistence: every message is gone
    workers.redis_proc.process.wait(10)
    workers.start_redis()
    for node in NODES[queues.TRAIN]:
        workers.start_worker(queues.TRAIN, node)
    finished = wait_finished(context, [job.id for job in jobs], 180)
    assert [job.state for job in finished] == ["succeeded"] * 3, [j.error for j in finished]
    for participant, job in zip(participants, finished, strict=True):
        _check_exactly_once(context, participant.id, job.id)
