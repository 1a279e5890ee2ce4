"""The evaluation job: the suite's rollouts on one stored policy, summarised into the store.

The suite (`interpretrt.carracing.suite`) runs the artefact in sandboxed processes; the train
seed is the track the policy's demonstrations were driven on.
"""

from __future__ import annotations

from typing import Any

from interpretrt.jobs.stages import StageFailed, StageRun


def evaluate_stage(run: StageRun) -> dict[str, Any]:
    """Run the suite profile named in the payload; returns the evaluation id and its summary."""
    from interpretrt.carracing.suite import evaluate_artifact, results_table, summarise
    from interpretrt.carracing.suite_conditions import suite_runs

    policy_id = run.payload.get("policy_id")
    if policy_id is None:
        raise StageFailed("an evaluation job needs `policy_id` in its payload")
    for existing in run.store.list_evaluations(int(policy_id)):
        if existing.job_id == run.job.id:
            return {"evaluation_id": existing.id, "policy_id": int(policy_id)}
    policy = run.store.get_policy(int(policy_id))
    train_seed = run.store.get_demonstration(policy.demonstration_ids[0]).track_seed \
        if policy.demonstration_ids else 0
    profile = str(run.payload.get("profile", "paper"))
    artifact = run.store.policy_weights(policy.id)
    bonus = _bonus_runs(run, policy.participant_id, train_seed)
    runs = suite_runs(train_seed, profile)
    total = len(bonus) + len(runs)
    done = 0

    def on_progress(count: int) -> None:
        nonlocal done
        done += count
        run.report(done / max(1, total), message=f"{done} of {total} rollouts")

    if bonus:
        bonus_results = evaluate_artifact(artifact, bonus, progress=on_progress)
        bonus_eas = sum(result.eas for result in bonus_results) / len(bonus_results)
        run.store.set_submission_evaluation(policy.participant_id, bonus_eas, job_id=run.job.id)
    results = evaluate_artifact(artifact, runs, progress=on_progress)
    evaluation = run.store.create_evaluation(policy.id, {
        "job_id": run.job.id, "suite": profile,
        "summary": {row["condition"]: row for row in summarise(results)},
        "results": results_table(results)})
    return {"evaluation_id": evaluation.id, "policy_id": policy.id}


def _bonus_runs(run: StageRun, participant_id: int, train_seed: int) -> list[Any]:
    """The bonus drives a submission's evaluation makes first (none for other evaluations, or
    once the bonus is recorded: a retried job does not drive them again)."""
    from interpretrt.store_api.errors import NotFound
    from interpretrt.trainer.bonus import bonus_runs, seen_fractions

    count = int(run.payload.get("bonus_starts") or 0)
    if count <= 0:
        return []
    try:
        if run.store.get_submission(participant_id).evaluated_at is not None:
            return []
    except NotFound:
        raise StageFailed(f"participant {participant_id} has not submitted: a bonus "
                          "evaluation needs a submission") from None
    starts: list[dict[str, Any]] = []
    n_tiles = None
    for demonstration in run.store.list_demonstrations(participant_id):
        starts.append(demonstration.start)
        n_tiles = n_tiles or (demonstration.metrics or {}).get("n_tiles")
    for policy in run.store.list_policies(participant_id):
        for rollout in run.store.list_rollouts(policy.id):
            starts.append(rollout.start)
            n_tiles = n_tiles or rollout.metrics.get("n_tiles")
    return bonus_runs(participant_id, train_seed, count, seen_fractions(starts, n_tiles))
