"""The Celery tasks of the training worker: `interpret.train` and `interpret.evaluate`.

Each task only names a job; `run_stage` claims it in the store, runs the stage, and moves a
train-and-test chain on. The `evaluate` queue runs both the test drive of a train-and-test
(child jobs of kind `rollout`) and whole evaluation-suite jobs (kind `evaluate`).
"""

from __future__ import annotations

import logging
from typing import Any

from celery.signals import worker_ready

from interpretrt.jobs import queues
from interpretrt.jobs.app import celery_app, queues_to_warm
from interpretrt.jobs.context import worker_context
from interpretrt.jobs.stages import StageRun, run_stage
from interpretrt.trainer.evaluation_stage import evaluate_stage
from interpretrt.trainer.testing_stage import run_test_drive
from interpretrt.trainer.training_stage import train_stage

log = logging.getLogger(__name__)


@celery_app.task(name=queues.TASK_TRAIN)
def train_task(job_id: str) -> dict[str, Any] | None:
    """Train the policy of a train-and-test (or of a standalone train job)."""
    return run_stage(worker_context(celery_app), job_id, train_stage)


def _evaluate_or_test(run: StageRun) -> dict[str, Any]:
    return evaluate_stage(run) if run.job.kind == queues.KIND_EVALUATE else run_test_drive(run)


@celery_app.task(name=queues.TASK_EVALUATE)
def evaluate_task(job_id: str) -> dict[str, Any] | None:
    """Test-drive a freshly trained policy, or run the evaluation suite on a stored one."""
    return run_stage(worker_context(celery_app), job_id, _evaluate_or_test)


@worker_ready.connect
def warm_up_training_worker(sender: Any = None, **_: Any) -> None:
    """Start the sandbox's fork server when a train or evaluate worker starts.

    Cold, it imports and exercises torch inside the first participant's job: that job cost 11.5
    CPU-s against 3.2 for the next ones (docs/benchmarks.md, "interpret bench load"). A worker
    that also consumes the restructure queue was warmed by the restructurer's handler already,
    and this one then costs one trivial child.
    """
    if not queues_to_warm(sender) & {queues.TRAIN, queues.EVALUATE}:
        return
    from interpretrt.policy.sandbox import warm_up

    log.info("training worker warm: sandbox ready in %.2f s", warm_up())
