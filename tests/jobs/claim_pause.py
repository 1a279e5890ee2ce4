"""A test hook for a worker: it receives a message and then sleeps before the task claims its job.

Started with `--include tests.jobs.claim_pause` (`System.start_worker(..., include=...)`), a
worker prints `claim_pause: received <task id>` once Redis handed it the message and before the
task body (which claims the job in the store) runs, then sleeps
`INTERPRET_TEST_PAUSE_BEFORE_CLAIM_S` seconds. A test kills it there: the job stays `queued` in the
store while its message sits unacknowledged in Redis. Only tests import this module.
"""

from __future__ import annotations

import os
import time
from typing import Any

from celery.signals import task_prerun

PAUSE_ENV = "INTERPRET_TEST_PAUSE_BEFORE_CLAIM_S"
RECEIVED = "claim_pause: received"


@task_prerun.connect
def pause_before_claim(task_id: str | None = None, **_: Any) -> None:
    print(f"{RECEIVED} {task_id}", flush=True)
    time.sleep(float(os.environ.get(PAUSE_ENV, "600")))
