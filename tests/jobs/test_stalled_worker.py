"""A test worker that stalls past its lease (SIGSTOP) and resumes (SIGCONT) after another worker
took its job over, with real Celery workers, a private Redis and the real store: the takeover
stores the one test drive and history entry, and the resumed worker stores nothing."""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator

import pytest

from interpretrt.jobs import chain, dispatch, queues
from interpretrt.jobs.context import JobContext
from interpretrt.jobs.reconciler import run_loop
from interpretrt.store_api.errors import NotFound
from tests.jobs.participants import enrol, wait_finished
from tests.jobs.system_under_test import System
from tests.support.services import wait_for

pytestmark = pytest.mark.slow

NODES = {queues.TRAIN: ["train1"], queues.EVALUATE: ["evaluate1", "evaluate2"]}


@pytest.fixture(scope="module")
def workers(system: System) -> Iterator[System]:
    for queue, nodes in NODES.items():
        for node in nodes:
            system.start_worker(queue, node)
    system.wait_workers_ready([node for nodes in NODES.values() for node in nodes])
    yield system


@pytest.fixture
def reconciler(context: JobContext) -> Iterator[None]:
    stop = threading.Event()
    thread = threading.Thread(target=run_loop, args=(context, stop, 0.5), daemon=True)
    thread.start()
    yield
    stop.set()
    thread.join(10)


def _running(context: JobContext, job_id: str) -> bool:
    try:
        return context.store.get_job(job_id).state == "running"
    except NotFound:  # the chain has not reached this step yet
        return False


def test_a_stalled_and_resumed_test_worker_stores_one_test_drive(
        workers: System, context: JobContext, reconciler: None) -> None:
    study = context.store.create_study("stalled worker")
    participant = enrol(context, study.id, "baseline", 700)
    job = dispatch.submit_train_and_test(context, participant.id, max_steps=1000)
    test_id = chain.child_id(job.id, "test")
    wait_for(lambda: _running(context, test_id), 120, "the test stage to start", interval_s=0.02)
    holder = context.store.get_job(test_id).worker
    assert holder is not None
    pid = int(holder.rsplit(":", 1)[1])
    node = next(n for n in NODES[queues.EVALUATE] if workers.workers[n].process.pid == pid)
    stalled = workers.workers[node]
    stalled.kill_group(signal.SIGSTOP)  # frozen: no heartbeat, no progress, the lease runs out
    try:
        (done,) = wait_finished(context, [job.id], 120)  # the other evaluate worker took over
    finally:
        stalled.kill_group(signal.SIGCONT)
    assert done.state == "succeeded", done.error
    child = context.store.get_job(test_id)
    assert child.attempts == 2 and child.worker != holder
    wait_for(lambda: "taken over by a newer attempt" in stalled.log(), 60,
             "the resumed worker to stop")

    (policy,) = context.store.list_policies(participant.id)
    (rollout,) = context.store.list_rollouts(policy.id)
    (entry,) = context.store.history(participant.id)
    assert rollout.job_id == test_id and entry.rollout_id == rollout.id
    assert entry.job_id == test_id
    assert context.store.get_participant(participant.id).tested_count == 1
    assert done.result["rollout_id"] == rollout.id
