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
    runs = suite_runs(train_seed, profile)
    done = 0

    def on_progress(count: int) -> None:
        nonlocal done
        done += count
        run.report(done / max(1, len(runs)), message=f"{done} of {len(runs)} rollouts")

    results = evaluate_artifact(run.store.policy_weights(policy.id), runs, progress=on_progress)
    evaluation = run.store.create_evaluation(policy.id, {
        "job_id": run.job.id, "suite": profile,
        "summary": {row["condition"]: row for row in summarise(results)},
        "results": results_table(results)})
    return {"evaluation_id": evaluation.id, "policy_id": policy.id}
