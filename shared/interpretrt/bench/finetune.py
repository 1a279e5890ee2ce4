"""`interpret bench finetune`: what fine-tuning in the simulator (InterPReT+) adds, held out.

On one training track, with the learn bench's demonstrations (`learn_curriculum`, one
demonstrator or the scripted profiles) and its structure (`learn.build_structure`):

1. train the structure (its recipe, `intent` by default, as the trainer does) and the MLP (the
   paper's recipe) on every demonstration;
2. fine-tune the trained structure as the trainer would (`policy.finetune.finetune`): short
   drives on the training track from the demonstrations' starts, no noise;
3. evaluate the untrained structure (its restructured values), the trained one, the fine-tuned
   one and the MLP over the suite's conditions (`learn.evaluate_models`, sandboxed).

The fine-tuning never drives what the robustness conditions hold out: unseen tracks, the edge
starts (a salted stream of their own; the report checks none of them is among the fine-tuning's
starts) and action noise. `nominal` (the training track's start line, where the first
demonstration starts) is held in: it is the participant's own view of their agent.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from interpretrt.bench.learn import INTENT_CONDITIONS, LearnConfig, Log, evaluate_models

MODELS = ("untrained", "structured", "finetuned", "mlp")


@dataclass
class FinetuneBenchConfig:
    """One run: the learn bench's settings (demonstrations, structure, recipe) and the search's."""

    learn: LearnConfig = field(default_factory=lambda: LearnConfig(recipe="intent",
                                                                   sizes=(12,)))
    budget_s: float = 40.0
    """The fine-tuning's wall-clock budget (the trainer's default)."""
    max_evaluations: int = 200
    finetune_seed: int = 0
    finetune_processes: int = 1
    """Sandbox children of the search (the trainer uses one)."""

    def to_dict(self) -> dict[str, Any]:
        return {**self.learn.to_dict(), "budget_s": self.budget_s,
                "max_evaluations": self.max_evaluations, "finetune_seed": self.finetune_seed,
                "finetune_processes": self.finetune_processes}


def _train(kind: str, demos: list[Any], config: LearnConfig, code: str | None) -> Any:
    from interpretrt.policy.training import train

    return train(kind, demos, config.bc_config(kind), code=code)


def search_config(budget_s: float = 40.0, max_evaluations: int = 200, seed: int = 0,
                  processes: int = 1, guard_drives: int = 0) -> Any:
    """The search's settings (`policy.finetune.FinetuneConfig`; the trainer's by default)."""
    from interpretrt.policy.finetune import FinetuneConfig

    return FinetuneConfig(budget_s=budget_s, max_evaluations=max_evaluations, seed=seed,
                          processes=processes, guard_drives=guard_drives)


def finetune_trained(trained: bytes, demos: list[Any], learn: LearnConfig, search: Any,
                     log: Log | None = None) -> tuple[Any, dict[str, Any]]:
    """Fine-tune a trained structure's artefact as the trainer does: short noise-free drives on
    the training track from the demonstrations' starts. Returns the `FinetuneResult` and what
    it held out (`held_out`: the edge starts it drove, which must be none)."""
    from interpretrt.carracing.suite_conditions import edge_starts, suite_runs
    from interpretrt.policy.finetune import finetune, finetune_runs, guard_runs

    starts = [demo.start for demo in demos]
    tuned = finetune(trained, learn.train_seed, starts, search)
    if log is not None:
        log(f"fine-tuning: {tuned.evaluations} candidates in {tuned.seconds:.1f} s, score "
            f"{tuned.score_before:.1f} -> {tuned.score_after:.1f}")
    runs = finetune_runs(learn.train_seed, starts, search)
    held_in = {repr(run.start) for run in runs}
    edges = {repr(start) for start in edge_starts(learn.train_seed, _edge_count(learn))}
    # the noise guard drives with noise, but never one of the evaluation's noise streams
    noisy = {(run.noise, run.noise_seed) for run in guard_runs(runs, search)}
    evaluated = {(run.noise, run.noise_seed)
                 for run in suite_runs(learn.train_seed, _profile(learn)) if run.noise}
    return tuned, {"edge_starts_among_finetune_starts": len(held_in & edges),
                   "finetune_starts": len(held_in), "noise": bool(noisy),
                   "noise_streams_shared_with_the_evaluation": len(noisy & evaluated),
                   "unseen_tracks": False}


def finetune_effect(models: dict[str, dict[str, float]], trained: str = "structured",
                    tuned: str = "finetuned") -> dict[str, Any]:
    """What fine-tuning did, from condition -> model -> EAS: `gain` (tuned - trained) per
    condition, `margins` (tuned - MLP) per robustness condition, `never_worse_than_trained`."""
    return {
        "gain": {name: row[tuned] - row[trained] for name, row in models.items()},
        "margins": {name: models[name][tuned] - models[name]["mlp"]
                    for name in INTENT_CONDITIONS},
        "never_worse_than_trained": all(row[tuned] >= row[trained] for row in models.values()),
    }


def run_finetune_bench(config: FinetuneBenchConfig, log: Log | None = None) -> dict[str, Any]:
    """The whole benchmark; returns the JSON object `interpret bench finetune --json` prints."""
    from concurrent.futures import ThreadPoolExecutor

    from interpretrt.bench.learn import build_structure, curriculum_demos
    from interpretrt.policy.training import prior_artifact

    learn = config.learn
    started = time.perf_counter()
    timings: dict[str, float] = {}
    _, demos = curriculum_demos(learn)
    structure = build_structure(learn)
    mark = time.perf_counter()
    with ThreadPoolExecutor(max_workers=min(2, learn.processes)) as pool:  # sandbox children
        structured = pool.submit(_train, "structured", demos, learn, structure.code)
        mlp = pool.submit(_train, "mlp", demos, learn, None)
        trained, baseline = structured.result(), mlp.result()
    timings["training_s"] = time.perf_counter() - mark
    search = search_config(config.budget_s, config.max_evaluations, config.finetune_seed,
                           config.finetune_processes)
    mark = time.perf_counter()
    tuned, held_out = finetune_trained(trained.artifact, demos, learn, search, log)
    timings["finetune_s"] = time.perf_counter() - mark
    artifacts = {"untrained": prior_artifact(structure.code), "structured": trained.artifact,
                 "finetuned": tuned.artifact, "mlp": baseline.artifact}
    mark = time.perf_counter()
    stats, per_run, deadlocks = evaluate_models(artifacts, learn, log)
    timings["suite_s"] = time.perf_counter() - mark
    timings["total_s"] = time.perf_counter() - started
    models = {name: {kind: stats[kind][name]["eas"] for kind in MODELS} for name in stats["mlp"]}
    return {
        "models": models,
        **finetune_effect(models),
        "edge_deadlocks": deadlocks,
        "held_out": held_out,
        "finetune": tuned.to_dict(),
        "details": stats,
        "per_run": per_run,
        "demonstration_steps": sum(len(demo.actions) for demo in demos),
        "config": config.to_dict(),
        "timings": timings,
    }


def _profile(learn: LearnConfig) -> Any:
    from interpretrt.bench.learn import resolve_profile

    return resolve_profile(learn.profile)


def _edge_count(learn: LearnConfig) -> int:
    return int(_profile(learn).edge_starts)
