"""Queue names, task names, and the stage each queue runs.

A train-and-test job is one row in the store and a chain of stages: `restructure` (only when the
used instruction set changed; skipped for the baseline) on the `restructure` queue, then `train`
on the `train` queue, then `rollout` (the nominal test drive) and `history` (the performance
history entry) on the `evaluate` queue. Each hop is a new message keyed by the job id.
"""

from __future__ import annotations

from typing import Final

RESTRUCTURE: Final = "restructure"
TRAIN: Final = "train"
EVALUATE: Final = "evaluate"
QUEUES: Final = (RESTRUCTURE, TRAIN, EVALUATE)

#: Celery task names, one per queue. Senders refer to tasks by name (`send_task`), so the
#: gateway never imports the worker code.
TASK_RESTRUCTURE: Final = "interpret.restructure"
TASK_TRAIN: Final = "interpret.train"
TASK_EVALUATE: Final = "interpret.evaluate"

TASK_FOR_QUEUE: Final = {RESTRUCTURE: TASK_RESTRUCTURE, TRAIN: TASK_TRAIN, EVALUATE: TASK_EVALUATE}

#: Job kinds the store holds and the stages each runs, in order.
KIND_TRAIN_AND_TEST: Final = "train_and_test"
KIND_RESTRUCTURE: Final = "restructure"
KIND_EVALUATE: Final = "evaluate"

#: The queue that runs a job of each kind (a `train_and_test` parent has no message of its own:
#: its stages are child jobs of the other kinds).
KIND_QUEUE: Final = {
    KIND_RESTRUCTURE: RESTRUCTURE,
    "train": TRAIN,
    "rollout": EVALUATE,
    KIND_EVALUATE: EVALUATE,
}

#: The message header that names the job a message carries (read by the broker inspection).
JOB_HEADER: Final = "interpret_job_id"
