"""The job chain's words and its one table: steps, the job kind each runs as, queues, stages.

The words, used the same way everywhere (docs/workers.md, "The job chain"):

- a **job** is one row in the store; its **kind** says what it does (`train_and_test`,
  `restructure`, `train`, `rollout`, `evaluate`);
- a train-and-test is a parent job and a chain of **steps**, each a child job with the id
  `<parent>-<step>`: `restructure` (only when the used instruction set changed; never for the
  baseline), `train`, `test`;
- a step's worker listens on a **queue** (`restructure`, `train`, `evaluate`) and runs the one
  Celery **task** of that queue;
- while it runs, a step reports progress through one or more **stages**, the names the
  participant's progress bar shows (`test` reports `rollout`, the nominal test drive, then
  `history`, the performance history entry), each filling a fixed share of the parent's bar.

`STEPS` is the only table of these; every other mapping here is derived from it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

from interpretrt.store_api.schemas import JobKind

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

#: The job kinds that are not a step of a chain: the parent itself (it has no message of its
#: own) and the evaluation suite run on a submitted policy.
KIND_TRAIN_AND_TEST: Final = "train_and_test"
KIND_EVALUATE: Final = "evaluate"


@dataclass(frozen=True)
class Step:
    """One step of a train-and-test chain."""

    name: str  #: the child job id's suffix (`<parent>-<name>`)
    kind: JobKind  #: the child job's kind in the store
    queue: str  #: the queue whose worker runs it
    stages: tuple[tuple[str, float], ...]  #: its progress stages and their share of the bar


#: The chain's steps in plan order (`restructure` is left out of a plan when not needed).
STEPS: Final = (
    Step("restructure", "restructure", RESTRUCTURE, (("restructure", 0.10),)),
    Step("train", "train", TRAIN, (("train", 0.75),)),
    Step("test", "rollout", EVALUATE, (("rollout", 0.13), ("history", 0.02))),
)
STEP: Final = {step.name: step for step in STEPS}
KIND_RESTRUCTURE: Final = STEP["restructure"].kind

#: The queue that runs a job of each kind.
KIND_QUEUE: Final = {**{step.kind: step.queue for step in STEPS}, KIND_EVALUATE: EVALUATE}
#: The stage a job of each kind reports first.
KIND_STAGE: Final = {**{step.kind: step.stages[0][0] for step in STEPS},
                     KIND_EVALUATE: KIND_EVALUATE}
#: The share of the parent's progress bar each stage fills.
STAGE_WEIGHTS: Final = {name: weight for step in STEPS for name, weight in step.stages}

#: The message header that names the job a message carries (read by the broker inspection).
JOB_HEADER: Final = "interpret_job_id"
