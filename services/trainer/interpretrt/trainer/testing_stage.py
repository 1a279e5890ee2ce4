"""The test stage of a train-and-test: the nominal drive of the new policy, then its history entry.

The drive runs in a sandbox child (the artefact may hold structure code): seen track, centre
start at speed 40, no noise. The seen track is the one the participant demonstrated on. The
rollout and the history entry are keyed by this job's id and the policy (the store keeps one of
each per key) and are written under this run's claim, so a re-run after a crash finds them
instead of adding a second entry, and a worker that stalled past its lease and resumed is refused
and stops without writing.
"""

from __future__ import annotations

from typing import Any

from interpretrt.jobs import chain
from interpretrt.jobs.stages import StageFailed, StageRun
from interpretrt.policy.errors import PolicyError, SandboxCrashed
from interpretrt.store_api import schemas as s
from interpretrt.trainer.drive import nominal_drive


def _policy_id(run: StageRun) -> int:
    if run.parent is None:
        policy_id = run.payload.get("policy_id")
    else:
        train_job = run.store.get_job(chain.child_id(run.parent.id, "train"))
        policy_id = (train_job.result or {}).get("policy_id")
    if policy_id is None:
        raise StageFailed("the train stage left no policy to test")
    return int(policy_id)


def _track_seed(run: StageRun, policy: s.Policy) -> int:
    if run.payload.get("track_seed") is not None:
        return int(run.payload["track_seed"])
    for demo_id in policy.demonstration_ids[:1]:
        return int(run.store.get_demonstration(demo_id).track_seed)
    return 0


def _existing_rollout(run: StageRun, policy_id: int) -> s.Rollout | None:
    for item in run.store.list_rollouts(policy_id):
        if item.job_id == run.job.id and item.purpose == "train_and_test":
            return item
    return None


def _drive(run: StageRun, policy: s.Policy) -> s.Rollout:
    from interpretrt.carracing.start import NOMINAL_START

    track_seed = _track_seed(run, policy)
    max_steps = int(run.payload.get("max_steps") or 1000)
    run.report(0.05, message=f"test drive on track {track_seed}")
    try:
        metrics, trajectory = nominal_drive(run.store.policy_weights(policy.id), track_seed,
                                            max_steps)
    except PolicyError as exc:
        if isinstance(exc, SandboxCrashed):
            raise  # killed from outside: worth another attempt
        raise StageFailed(f"the test drive failed: {exc}") from exc
    eas = metrics.get("eas")
    meta = s.RolloutCreate(purpose="train_and_test", job_id=run.job.id, attempt=run.attempt,
                           track_seed=track_seed,
                           start=NOMINAL_START.to_dict(), metrics=metrics,
                           eas=float(eas) if eas is not None else None)
    with run.writing():
        return run.store.create_rollout(policy.id, meta, trajectory=trajectory)


def run_test_drive(run: StageRun) -> dict[str, Any]:
    """Drive the nominal test and add the history entry; returns their ids and the EAS."""
    policy = run.store.get_policy(_policy_id(run))
    rollout = _existing_rollout(run, policy.id) or _drive(run, policy)
    with run.writing():
        run.store.update_policy(policy.id, nominal_eas=rollout.eas, job_id=run.job.id,
                                attempt=run.attempt)
    run.report(0.0, stage="history", message="adding the history entry")
    entry = next((item for item in run.store.history(run.participant_id)
                  if item.policy_id == policy.id), None)
    if entry is None:
        with run.writing():
            entry = run.store.add_history(run.participant_id, policy.id, nominal_eas=rollout.eas,
                                          rollout_id=rollout.id, job_id=run.job.id,
                                          attempt=run.attempt)
    run.report(1.0, force=True, message="history entry added")
    return {"policy_id": policy.id, "rollout_id": rollout.id, "history_id": entry.id,
            "nominal_eas": rollout.eas}
