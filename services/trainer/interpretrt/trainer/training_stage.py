"""The train stage: fit the agent's structure (or the baseline MLP) to the used demonstrations.

Reads the demonstrations marked used and, for a structured agent, its current structure; trains
with `interpretrt.policy.training.train` (which runs structure code only in the sandbox);
stores the policy with its safetensors artefact, keyed by this job's id (the store keeps one
policy per job) and under this run's claim, so a re-run after a crash finds it instead of storing
a second one and a worker whose claim was taken over stores nothing.

A structure is trained with `DEFAULT_RECIPE` (policy/intent.py; the job's payload may name
another, `"recipe": "paper"` for the paper's) and, before it is stored, checked against its
untrained prior (policy/learned_check.py): what training broke is said in words in the
artefact (`sections["learned_check"]`, which the strategy page reads) and in the job's result
(`learned_check`), which the history reads. The MLP always gets the paper's recipe.

With `"finetune": true` in the payload (InterPReT+, a study protocol's `finetune`; off by
default, so the paper's conditions stay as they were), a trained structure is then tuned for
speed on the participant's track from their demonstrations' starts (policy/finetune.py), before
the check, so the check judges what the person will drive. What changed is said in words in
the artefact (`sections["finetune"]`, on the strategy page) and in the job's result
(`finetune`). A fine-tuning that fails keeps the trained policy and says why.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from interpretrt.demonstration import Demonstration, DemonstrationError
from interpretrt.jobs.stages import StageFailed, StageRun
from interpretrt.policy.errors import PolicyError, SandboxCrashed
from interpretrt.store_api import schemas as s

SECTIONS = ("variables", "description", "connections", "code")
#: The structure's training recipe (policy/intent.py); docs/benchmarks.md has the figures.
DEFAULT_RECIPE = "intent"


def _existing_policy(run: StageRun) -> s.Policy | None:
    for policy in run.store.list_policies(run.participant_id):
        if policy.job_id == run.job.id:
            return policy
    return None


def _used_demonstrations(run: StageRun) -> tuple[list[int], list[Demonstration]]:
    records = run.store.list_demonstrations(run.participant_id, used=True)
    if not records:
        raise StageFailed("no demonstrations are marked used: drive at least one demonstration "
                          "(or mark one used) before training")
    ids = [record.id for record in records]
    try:
        demos = [Demonstration.from_npz(run.store.demonstration_npz(i)) for i in ids]
    except DemonstrationError as exc:
        raise StageFailed(f"a used demonstration cannot be read: {exc}") from exc
    return ids, demos


def _structure(run: StageRun) -> dict[str, Any]:
    agent = run.store.get_agent(run.participant_id)
    if not agent.structure or not agent.structure.get("code"):
        raise StageFailed("the agent has no structure to train yet: restructure it first")
    return agent.structure


#: The share of the train stage's bar the batches fill; the check of what was learned and the
#: store write take the rest, so the bar never steps back after the last batch.
BATCHES_SHARE = 0.9
#: With fine-tuning (which takes longer than the batches), the batches fill this share and the
#: fine-tuning's generations the rest up to `BATCHES_SHARE`.
BATCHES_SHARE_FINETUNE = 0.3


def _progress_callback(run: StageRun, n_batches: int,
                       share: float = BATCHES_SHARE) -> Callable[[int, float], None]:
    # Every batch reaches this callback; `run.report` sends at most ten events a second, and
    # the first batch always, so the bar moves as soon as training does.
    def on_progress(batch: int, loss: float) -> None:
        run.report(share * batch / max(1, n_batches),
                   message=f"batch {batch} of {n_batches}",
                   batch=batch, batches=n_batches, loss=loss,
                   force=batch in (1, n_batches))
    return on_progress


def _config(run: StageRun, kind: str = "mlp") -> Any:
    from interpretrt.policy.intent import recipe_options
    from interpretrt.policy.training import BCConfig

    n_batches = run.payload.get("n_batches")
    compiled = run.context.settings.compiled_step  # the worker's own setting
    options: dict[str, Any] = {"compiled_step": compiled}
    if n_batches:
        options["n_batches"] = int(n_batches)
    if kind == "structured":
        recipe = str(run.payload.get("recipe") or DEFAULT_RECIPE)
        instructions = [str(text) for text in run.payload.get("instructions") or []]
        try:
            options.update(recipe_options(recipe, instructions))
        except ValueError as exc:
            raise StageFailed(f"the training job asks for an unknown recipe: {exc}") from exc
    return BCConfig(**options)


def train_stage(run: StageRun) -> dict[str, Any]:
    """Train and store the policy; returns `{"policy_id", "final_loss", ...}`."""
    from interpretrt.policy.training import train

    existing = _existing_policy(run)
    if existing is not None:
        final_loss = existing.loss_curve[-1] if existing.loss_curve else None
        return {"policy_id": existing.id, "final_loss": final_loss}
    demo_ids, demos = _used_demonstrations(run)
    kind = str(run.payload.get("policy_kind", "mlp"))
    structure = _structure(run) if kind == "structured" else {}
    config = _config(run, kind)
    tune = kind == "structured" and bool(run.payload.get("finetune", False))
    run.report(0.0, message=f"training on {len(demos)} demonstrations")
    sections = {name: structure.get(name, "") for name in SECTIONS} if structure else None
    try:
        result = train(kind, demos, config, code=structure.get("code"),
                       progress=_progress_callback(
                           run, int(config.n_batches),
                           BATCHES_SHARE_FINETUNE if tune else BATCHES_SHARE),
                       # one pipe message a batch: the first one shows at once, and the cost is
                       # small next to a batch (docs/benchmarks.md, "training progress")
                       progress_every=1, sections=sections)
    except PolicyError as exc:
        if isinstance(exc, SandboxCrashed):
            raise  # the child was killed from outside (out of memory?): worth another attempt
        raise StageFailed(f"training failed: {exc}") from exc
    loss_curve = [float(value) for value in result.loss_curve]
    artifact, check, tuned = result.artifact, None, None
    if tune:
        artifact, tuned = _finetuned(run, artifact, demos)
    if kind == "structured" and run.payload.get("check_learned", True):
        run.report(0.95, message="checking what was learned: short drives", force=True)
        artifact, check = _checked(artifact, structure, demos)
    meta = s.PolicyCreate(
        kind=kind, job_id=run.job.id, attempt=run.attempt, instructions=_instruction_refs(run),
        demonstration_ids=demo_ids, variables=structure.get("variables", ""),
        description=structure.get("description", ""),
        connections=structure.get("connections", ""), code=structure.get("code", ""),
        summary=_summary(structure, result), loss_curve=loss_curve)
    with run.writing():
        policy = run.store.create_policy(run.participant_id, meta, artifact)
    run.report(1.0, message="policy stored", force=True)
    out = {"policy_id": policy.id, "final_loss": loss_curve[-1] if loss_curve else None,
           "train_seconds": float(result.seconds),
           # how the batches ran (policy/compiled_step.py): for experimenters reading a job
           "step_mode": result.step_mode, "step_note": result.step_note,
           "recipe": {"anchor": config.anchor, "holdout": config.holdout,
                      "kept_batch": result.best_batch}}
    if check is not None:
        out["learned_check"] = check
    if tuned is not None:
        out["finetune"] = tuned
    return out


def _track(demos: list[Demonstration]) -> int:
    """The participant's track: the one most of the used demonstrations were driven on."""
    from collections import Counter

    return int(Counter(d.track_seed for d in demos).most_common(1)[0][0])


def _finetuned(run: StageRun, artifact: bytes, demos: list[Demonstration]
               ) -> tuple[bytes, dict[str, Any]]:
    """(the artefact, fine-tuned when something faster was found; what happened, as a dict)."""
    from interpretrt.policy.finetune import FinetuneConfig, finetune

    track = _track(demos)
    # the worker's own budget (INTERPRET_JOBS_FINETUNE_BUDGET_S): a job cannot ask for more
    config = FinetuneConfig(budget_s=float(run.context.settings.finetune_budget_s),
                            guard_drives=int(run.context.settings.finetune_guard_drives))
    span = BATCHES_SHARE - BATCHES_SHARE_FINETUNE
    run.report(BATCHES_SHARE_FINETUNE, message="practising on your track in the simulator",
               force=True)
    try:
        result = finetune(artifact, track, [d.start for d in demos if d.track_seed == track],
                          config, progress=lambda share, message: run.report(
                              BATCHES_SHARE_FINETUNE + span * share, message=message))
    except PolicyError as exc:  # the trained policy is kept: fine-tuning is a bonus
        return artifact, {"improved": False, "messages": [],
                          "error": f"the fine-tuning could not run: {exc}"}
    return result.artifact, result.to_dict()


def _checked(artifact: bytes, structure: dict[str, Any], demos: list[Demonstration]
             ) -> tuple[bytes, dict[str, Any]]:
    """(the artefact with the learned-values check in its sections, the check as a dict)."""
    from interpretrt.policy.artifact import load_artifact, save_artifact
    from interpretrt.policy.learned_check import check_learned
    from interpretrt.policy.training import prior_artifact

    try:
        check = check_learned(artifact, prior_artifact(structure["code"]), _track(demos), demos)
    except PolicyError as exc:  # the check never costs the person their trained policy
        return artifact, {"ok": None, "messages": [], "error": f"the check could not run: {exc}"}
    found = check.to_dict()
    stored = load_artifact(artifact)
    stored.sections = {**stored.sections,
                       "learned_check": {"ok": found["ok"], "messages": found["messages"]}}
    return save_artifact(stored), found


def _instruction_refs(run: StageRun) -> list[dict[str, Any]]:
    """The instructions this chain trained with (as submitted), with their ids where known."""
    texts = [str(text) for text in run.payload.get("instructions") or []]
    if not texts:
        return []
    by_text = {item.text: item.id for item in run.store.list_instructions(run.participant_id)}
    return [{"id": by_text[text], "text": text} for text in texts if text in by_text]


def _summary(structure: dict[str, Any], result: Any) -> str:
    """The strategy in English (structured agents); the baseline MLP has none."""
    return str(structure.get("description", ""))
