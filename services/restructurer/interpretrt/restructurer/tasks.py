"""The Celery task of the restructure worker: `interpret.restructure`.

It turns the instruction set recorded in the job (the participant's used instructions when the
job was submitted) into a structure with `pipeline.restructure` (the provider from settings,
offline by default) and makes it the agent's current structure. A re-run of the same job finds
the structure it already set (the agent records the job id) and does not set it twice.
"""

from __future__ import annotations

import logging
from typing import Any

from celery.signals import worker_ready

from interpretrt.jobs import queues
from interpretrt.jobs.app import celery_app, queues_to_warm
from interpretrt.jobs.context import worker_context
from interpretrt.jobs.stages import StageFailed, StageRun, run_stage

log = logging.getLogger(__name__)

STRUCTURE_FIELDS = ("variables", "description", "connections", "code", "provider", "model",
                    "instructions", "unmapped", "notes")


def restructure_stage(run: StageRun) -> dict[str, Any]:
    """Restructure from the job's instructions; returns the structure version and cache use."""
    from interpretrt.restructurer.errors import RestructureFailed
    from interpretrt.restructurer.pipeline import restructure

    agent = run.store.get_agent(run.participant_id)
    if agent.structure_job_id == run.job.id:
        return {"structure_version": agent.structure_version, "cached": True}
    instructions = [str(text) for text in run.payload.get("instructions") or []]
    run.report(0.1, message=f"restructuring from {len(instructions)} instructions")
    try:
        result = restructure(instructions)
    except RestructureFailed as exc:
        raise StageFailed(str(exc)) from exc
    record = {name: _field(result.structure, name) for name in STRUCTURE_FIELDS}
    record["instructions"] = instructions  # what the chain compares to decide on restructuring
    agent = run.store.set_structure(run.participant_id, record, job_id=run.job.id)
    run.report(1.0, force=True, message="structure ready")
    return {"structure_version": agent.structure_version, "cached": bool(result.cached),
            "restructure_attempts": int(result.attempts),
            "unmapped": list(record.get("unmapped") or [])}


def _field(structure: Any, name: str) -> Any:
    value = getattr(structure, name, None)
    if name in ("instructions", "unmapped", "notes"):
        return [str(item) for item in value or []]
    return "" if value is None else str(value)


@celery_app.task(name=queues.TASK_RESTRUCTURE)
def restructure_task(job_id: str) -> dict[str, Any] | None:
    """Restructure the agent of a train-and-test (or of a standalone restructure job)."""
    return run_stage(worker_context(celery_app), job_id, restructure_stage)


@worker_ready.connect
def warm_up_restructure_worker(sender: Any = None, **_: Any) -> None:
    """Load the sentence encoder and start the sandbox's fork server when the worker starts.

    Cold, they cost the first participant 10-15 s; warm, an offline restructure takes well
    under a second. Workers of the other queues skip this.
    """
    if queues.RESTRUCTURE not in queues_to_warm(sender):
        return
    from interpretrt.policy.sandbox import warm_up
    from interpretrt.restructurer import embedding

    embedding.model()
    seconds = warm_up()
    log.info("restructure worker warm: sentence encoder loaded, sandbox ready in %.2f s", seconds)
