"""Setting up participants in the real store for the job tests."""

from __future__ import annotations

import time

from interpretrt.jobs.context import JobContext
from interpretrt.store_api import schemas as s
from tests.support.factories import synthetic_demonstration

INSTRUCTIONS = ("slow down before turns", "stay in the middle of the road")


def enrol(context: JobContext, study_id: int, condition: str, seed: int) -> s.Participant:
    """A participant with one used demonstration (and instructions in the interpret arm)."""
    participant = context.store.create_participant(study_id, condition=condition)  # type: ignore[arg-type]
    context.store.add_demonstration(participant.id, synthetic_demonstration(seed).to_npz())
    if condition == "interpret":
        for text in INSTRUCTIONS:
            context.store.add_instruction(participant.id, text)
    return participant


def wait_finished(context: JobContext, job_ids: list[str], timeout_s: float) -> list[s.Job]:
    """Poll the store until every job succeeded or failed."""
    deadline = time.monotonic() + timeout_s
    pending = set(job_ids)
    finished: dict[str, s.Job] = {}
    while pending and time.monotonic() < deadline:
        for job_id in list(pending):
            job = context.store.get_job(job_id)
            if job.state in ("succeeded", "failed"):
                finished[job_id] = job
                pending.discard(job_id)
        time.sleep(0.25)
    if pending:
        states = {job_id: context.store.get_job(job_id).state for job_id in pending}
        raise AssertionError(f"jobs still unfinished after {timeout_s:.0f} s: {states}")
    return [finished[job_id] for job_id in job_ids]
