"""Recovery without waiting out leases or Redis timeouts, through real processes (a private
Redis, the real store, real Celery workers, the reconciler's loop):

- a trainer killed with SIGKILL mid-job is noticed by its missed heartbeats and its job re-sent
  once, long before its 10-minute lease would have run out;
- a worker killed after Redis handed it a message and before it claimed the job leaves the job
  `queued` with its message unacknowledged: the reconciler sends it again after the queued
  grace, not after Redis' visibility timeout;
- the store killed while a job trains and started again on the same port and database: the
  trainer's policy write waits for it, and the job finishes with one row of each kind.

Timings are the benchmark's (`tests/jobs/recovery_bench.py`); these tests check what happened,
in the store's own timestamps where order matters.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator

import pytest

from interpretrt.jobs import chain, dispatch, queues
from interpretrt.jobs.broker_inspection import inspect_broker
from interpretrt.jobs.context import JobContext
from interpretrt.jobs.reconciler import run_loop
from interpretrt.jobs.store_client import JobStoreClient
from interpretrt.store_api.errors import NotFound
from tests.jobs.claim_pause import RECEIVED
from tests.jobs.participants import enrol, wait_finished
from tests.jobs.system_under_test import System
from tests.support.services import Service, wait_for

pytestmark = pytest.mark.slow

#: A lease and a visibility timeout far longer than the tests: whatever recovers a job here, it
#: is not them. Heartbeats every second, lost after three missed.
RECOVERY = {
    "INTERPRET_JOBS_LEASE_S": "600",
    "INTERPRET_JOBS_VISIBILITY_TIMEOUT_S": "1200",
    "INTERPRET_JOBS_HEARTBEAT_INTERVAL_S": "1",
    "INTERPRET_JOBS_HEARTBEAT_MISSES": "3",
}
NODES = {queues.TRAIN: ["train1", "train2"], queues.EVALUATE: ["evaluate1"]}


@pytest.fixture(scope="module")
def tuned(system: System) -> System:
    system.env.update(RECOVERY)
    return system


@pytest.fixture(scope="module")
def context(tuned: System) -> Iterator[JobContext]:
    ctx = JobContext.create(tuned.jobs_settings(),
                            store=JobStoreClient(tuned.store_url, "dev-store-token"))
    yield ctx
    ctx.close()


@pytest.fixture(scope="module")
def workers(tuned: System) -> Iterator[System]:
    for queue, nodes in NODES.items():
        for node in nodes:
            tuned.start_worker(queue, node)
    tuned.wait_workers_ready([node for nodes in NODES.values() for node in nodes])
    yield tuned


@pytest.fixture(scope="module")
def study_id(context: JobContext) -> int:
    return context.store.create_study("recovery").id


@pytest.fixture
def reconciler(context: JobContext) -> Iterator[None]:
    stop = threading.Event()
    thread = threading.Thread(target=run_loop, args=(context, stop, 0.5), daemon=True)
    thread.start()
    yield
    stop.set()
    thread.join(30)


def _check_exactly_once(context: JobContext, participant_id: int, job_id: str) -> None:
    (policy,) = context.store.list_policies(participant_id)
    assert policy.job_id == chain.child_id(job_id, "train")
    (rollout,) = context.store.list_rollouts(policy.id)
    (entry,) = context.store.history(participant_id)
    assert entry.policy_id == policy.id and entry.rollout_id == rollout.id
    assert context.store.get_participant(participant_id).tested_count == 1


def _training(context: JobContext, train_id: str) -> bool:
    try:
        child = context.store.get_job(train_id)
    except NotFound:  # the chain has not created it yet
        return False
    return child.state == "running" and child.progress > 0.02


def _holder(workers: System, context: JobContext, train_id: str) -> tuple[str, Service]:
    holder = context.store.get_job(train_id).worker
    assert holder is not None
    pid = int(holder.rsplit(":", 1)[1])
    node = next(n for n in NODES[queues.TRAIN] if workers.workers[n].process.pid == pid)
    return node, workers.workers[node]


def test_a_killed_trainer_is_noticed_by_its_heartbeats_long_before_its_lease(
        workers: System, context: JobContext, study_id: int, reconciler: None) -> None:
    participant = enrol(context, study_id, "baseline", 800)
    job = dispatch.submit_train_and_test(context, participant.id, n_batches=3000)
    train_id = chain.child_id(job.id, "train")
    wait_for(lambda: _training(context, train_id), 120, "the train stage to be under way")
    node, trainer = _holder(workers, context, train_id)
    first = context.store.get_job(train_id)
    assert first.deadline is not None
    trainer.kill_group(signal.SIGKILL)
    trainer.process.wait(10)
    try:
        (done,) = wait_finished(context, [job.id], 300)  # half the lease
    finally:
        workers.start_worker(queues.TRAIN, node)
    assert done.state == "succeeded", done.error
    child = context.store.get_job(train_id)
    assert (child.attempts, child.resends) == (2, 1)  # taken back and sent once
    assert child.started_at is not None and child.started_at < first.deadline
    _check_exactly_once(context, participant.id, job.id)
    workers.wait_workers_ready(NODES[queues.TRAIN])


def test_a_message_received_but_never_claimed_is_sent_again_after_the_grace(
        workers: System, context: JobContext, study_id: int, reconciler: None) -> None:
    queue = queues.TRAIN
    for node in NODES[queue]:  # only the pausing worker takes train messages
        workers.workers[node].stop()
    paused = workers.start_worker(queue, "train-paused", include=("tests.jobs.claim_pause",))
    workers.wait_workers_ready(["train-paused"])
    participant = enrol(context, study_id, "baseline", 810)
    job = dispatch.submit_train_and_test(context, participant.id)
    train_id = chain.child_id(job.id, "train")
    wait_for(lambda: f"{RECEIVED} {train_id}" in paused.log(), 120,
             "the pausing worker to receive the train message")
    assert train_id in inspect_broker(context.redis, context.settings.key_prefix).delivered
    paused.kill_group(signal.SIGKILL)  # dies holding the message, before the claim
    paused.process.wait(10)
    del workers.workers["train-paused"]
    assert context.store.get_job(train_id).attempts == 0
    for node in NODES[queue]:
        workers.start_worker(queue, node)
    (done,) = wait_finished(context, [job.id], 240)  # Redis would wait 1200 s
    assert done.state == "succeeded", done.error
    child = context.store.get_job(train_id)
    assert (child.attempts, child.resends) == (1, 1)  # never claimed by the dead worker
    _check_exactly_once(context, participant.id, job.id)
    # the dead worker's copy is still unacknowledged in Redis; delivered again (after the
    # visibility timeout) it would find the job succeeded and return at once
    assert train_id in inspect_broker(context.redis, context.settings.key_prefix).delivered
    workers.wait_workers_ready(NODES[queue])


def test_a_store_outage_mid_job_ends_in_one_result_once_the_store_is_back(
        workers: System, context: JobContext, study_id: int, reconciler: None) -> None:
    participant = enrol(context, study_id, "baseline", 820)
    # 6000 batches: on a fast moment of the machine 1500 took 0.9 s, over before a poll saw the
    # stage running (CI timed out so); these take 3-15 s, the store is killed within them.
    job = dispatch.submit_train_and_test(context, participant.id, n_batches=6000)
    train_id = chain.child_id(job.id, "train")
    wait_for(lambda: _training(context, train_id), 120, "the train stage to be under way")
    _, trainer = _holder(workers, context, train_id)
    seen = len(trainer.log())
    assert workers.store_proc is not None
    workers.store_proc.kill_group(signal.SIGKILL)  # a crash: no goodbye to open connections
    workers.store_proc.process.wait(10)

    def retrying_a_result_write() -> bool:
        # the policy write, or the stage's completion when the policy got in before the kill
        # (a fast moment of the machine can finish the batches within the poll above)
        lines = trainer.log()[seen:].splitlines()
        return any(("/policies failed" in line or f"{train_id}/complete failed" in line)
                   and "retrying" in line for line in lines)

    try:  # training goes on without the store; then its result writes wait for it
        wait_for(retrying_a_result_write, 240, "the trainer to retry writing its result",
                 interval_s=0.5)
    finally:
        workers.start_store()  # the same port and SQLite file
    (done,) = wait_finished(context, [job.id], 240)
    assert done.state == "succeeded", done.error
    _check_exactly_once(context, participant.id, job.id)
    assert context.store.get_job(train_id).result["policy_id"] == \
        context.store.list_policies(participant.id)[0].id
