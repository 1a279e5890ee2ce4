"""`interpret bench learn`: does a structure learn more robustly from imperfect demonstrations?

Holds `LearnConfig`, `run_learn(config) -> dict` (the benchmark's JSON object) and the verdict
against the paper's bar (`bar_verdict`). The steps, all on one training track:

1. drive the demonstration curriculum (`learn_curriculum`: scripted layperson teachers, seeded);
2. restructure the instructions with the offline restructurer (or take a prototype structure
   from `learn_structures` when `variant` says so);
3. for each curriculum size (0, 1, 2, 3, 4, 6, 8, 12 demonstrations by default) train the
   structure and the MLP on the same first demonstrations with the same recipe (`BCConfig`) and
   roll each out once on the nominal start (size 0: both as initialised, untrained: the
   structure with the values the restructurer gave it); `demo_steps_to_45` is the demonstration
   steps of the smallest size whose nominal EAS reaches 45 (None if none does);
4. evaluate both models trained on the whole curriculum over the suite's conditions
   (`interpretrt.carracing.suite`, the `quick` profile unless told), inside sandbox children, both
   cores busy.

The bar is the paper's result: the structure ahead of the MLP by at least 8 EAS on unseen tracks,
edge-case starts and noise (the two noise levels averaged, as the paper reports one noisy
condition), with at most about half the demonstration steps to reach a nominal 45. Next to each
difference, `bar.ci95` gives a 95% bootstrap interval over the runs and `bar.settled` whether the
runs decide the margin either way (`learn_stats`): the quick profile's few runs often do not.

Both models are always evaluated through `evaluate_artifact`, the same sandboxed path, so neither
gets a faster or different runtime. This module trains and measures; it never edits a structure.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace
from typing import Any

from interpretrt.bench.learn_curriculum import DEFAULT_SIZES, curriculum, drive_curriculum
from interpretrt.bench.learn_stats import bar_intervals

DEFAULT_INSTRUCTIONS = (
    "stay in the middle of the road",
    "slow down before sharp corners",
    "go fast on the straights",
)
#: Nominal EAS a model must reach for `demo_steps_to_45`.
TARGET_EAS = 45.0
#: The paper's margin on the robustness conditions.
MARGIN = 8.0
#: The structure may use at most this share of the MLP's demonstration steps ("about half").
STEPS_RATIO = 0.6
#: The conditions the robustness bar is about (the noise levels are averaged into one).
BAR_CONDITIONS = ("unseen", "edge", "noise")
MODELS = ("structured", "mlp")

Log = Callable[[str], None]


def micro_profile(max_steps: int = 120) -> Any:
    """One run per condition, each cut at `max_steps`: for tests of the benchmark's plumbing."""
    from interpretrt.carracing.suite_conditions import SuiteProfile

    return SuiteProfile(name="micro", unseen_tracks=1, starts_per_track=1, edge_starts=1,
                        noise_runs=1, max_steps=max_steps)


def resolve_profile(name: str) -> Any:
    """`quick`, `paper` (the suite's profiles) or `micro` (see `micro_profile`)."""
    from interpretrt.carracing.suite_conditions import get_profile

    return micro_profile() if name == "micro" else get_profile(name)


@dataclass
class LearnConfig:
    """What one benchmark run does."""

    train_seed: int = 0
    """The training track: demonstrations, the nominal rollouts and the seen-track conditions."""
    seed: int = 0
    """Seeds the curriculum's starts and teachers and the training's batch order."""
    init_seed: int = 0
    """Seeds the MLP's initialisation (apart from `seed`: see `BCConfig.init_seed`)."""
    profile: str = "quick"
    """Suite profile for the per-condition table: quick, paper or micro."""
    instructions: tuple[str, ...] = DEFAULT_INSTRUCTIONS
    """The instructions the structure is restructured from."""
    sizes: tuple[int, ...] = DEFAULT_SIZES
    """Curriculum sizes (numbers of demonstrations) to train at; the largest is the full set."""
    n_batches: int = 800
    """Behaviour-cloning batches (the paper: 800)."""
    step_scale: str = "none"
    """`none` (the paper's Adam) or `init` (each parameter's step scaled by its initial size)."""
    keep_best: bool = False
    """Keep the weights with the lowest loss on a fixed sample (see `BCConfig.keep_best`)."""
    variant: str = "offline"
    """`offline`: the offline restructurer's structure; otherwise a `learn_structures` prototype."""
    demo_max_steps: int = 1000
    """Cut every demonstration at this many steps."""
    processes: int = 2
    """Worker processes (cores) for driving, training and evaluating."""
    stop_on_eas: bool = False
    """Stop on driving score: train for 1/4, 1/2 and all of `n_batches` and keep the model whose
    nominal EAS is highest (what a person watching the car would keep)."""

    def __post_init__(self) -> None:
        if not self.sizes or any(int(s) < 0 for s in self.sizes) or max(self.sizes) < 1:
            raise ValueError(f"sizes must be demonstration counts (0 = untrained) with at least "
                             f"one positive, got {self.sizes}")
        self.sizes = tuple(sorted({int(s) for s in self.sizes}))
        if not self.instructions:
            raise ValueError("give at least one instruction (the structure is built from them)")
        if self.processes < 1:
            raise ValueError(f"processes must be at least 1, got {self.processes}")

    def batch_candidates(self) -> tuple[int, ...]:
        """The training lengths tried: just `n_batches`, or three with `stop_on_eas`."""
        if not self.stop_on_eas:
            return (self.n_batches,)
        return tuple(sorted({max(1, self.n_batches // 4), max(1, self.n_batches // 2),
                             self.n_batches}))

    def bc_config(self) -> Any:
        from interpretrt.policy.training import BCConfig

        return BCConfig(n_batches=self.n_batches, seed=self.seed, init_seed=self.init_seed,
                        step_scale=self.step_scale, keep_best=self.keep_best)

    def to_dict(self) -> dict[str, Any]:
        return {"train_seed": self.train_seed, "seed": self.seed, "init_seed": self.init_seed,
                "profile": self.profile,
                "instructions": list(self.instructions), "sizes": list(self.sizes),
                "n_batches": self.n_batches, "step_scale": self.step_scale,
                "keep_best": self.keep_best, "stop_on_eas": self.stop_on_eas,
                "variant": self.variant,
                "demo_max_steps": self.demo_max_steps, "processes": self.processes}


def build_structure(config: LearnConfig) -> Any:
    """The structure to train: restructured from the instructions, or a named prototype."""
    if config.variant == "offline":
        from interpretrt.restructurer.offline import OfflineRestructurer

        return OfflineRestructurer().restructure(list(config.instructions))
    from interpretrt.bench.learn_structures import prototype_code
    from interpretrt.policy.structure import Structure

    # A prototype is code only: it stands for what the library would build for the default
    # instructions, so it does not depend on the restructurer (nor on its state mid-edit).
    return Structure(code=prototype_code(config.variant), provider="prototype",
                     model=config.variant, instructions=list(config.instructions),
                     notes=[f"the prototype structure {config.variant!r} of "
                            "interpretrt.bench.learn_structures"])


def _nominal_run(train_seed: int, max_steps: int) -> Any:
    from interpretrt.carracing.start import NOMINAL_START
    from interpretrt.carracing.suite_conditions import RunSpec

    return RunSpec("nominal", train_seed, NOMINAL_START, max_steps=max_steps)


def _train_and_drive(kind: str, demos: Sequence[Any], config: LearnConfig, code: str | None,
                     nominal: Any) -> dict[str, Any]:
    """Train one model on `demos`, roll it out on the nominal start; its artefact and result."""
    from interpretrt.carracing.suite import evaluate_artifact
    from interpretrt.policy.training import train

    best: dict[str, Any] | None = None
    for n_batches in config.batch_candidates():
        bc = replace(config.bc_config(), n_batches=n_batches)
        result = train(kind, list(demos), bc, code=code)
        (run,) = evaluate_artifact(result.artifact, [nominal], processes=1, chunks_per_process=1)
        if best is None or run.eas > best["nominal"].eas:
            best = {"result": result, "nominal": run, "n_batches": n_batches}
    assert best is not None  # batch_candidates is never empty
    return best


def _untrained_nominal(kind: str, code: str | None, config_dict: dict[str, Any],
                      run: Any) -> dict[str, Any]:
    """Sandbox body: roll out the model as built, before any training (size 0)."""
    from interpretrt.carracing.suite import run_lockstep
    from interpretrt.policy.runtime import as_batch_policy
    from interpretrt.policy.training import BCConfig, build_model

    model, _, _ = build_model(kind, BCConfig.from_dict(config_dict), code)
    (result,) = run_lockstep(as_batch_policy(model), [run], batch=1)
    return result.metrics()


def _drive_untrained(kind: str, config: LearnConfig, code: str | None,
                     nominal: Any) -> dict[str, Any]:
    """Size 0: the structure as restructured (its initial values), the MLP as initialised."""
    from interpretrt.carracing.suite import RunResult
    from interpretrt.policy.drives import EpisodeMetrics
    from interpretrt.policy.sandbox import run_sandboxed

    metrics = run_sandboxed(_untrained_nominal, kind, code, config.bc_config().to_dict(),
                            nominal, result=EpisodeMetrics)
    return {"result": None, "nominal": RunResult.from_metrics(nominal, metrics.model_dump())}


def learning_curve(demos: Sequence[Any], config: LearnConfig, code: str,
                   log: Log | None = None) -> list[dict[str, Any]]:
    """Train both models at every size and roll them out on the nominal start.

    Returns one row per size: `demos`, `steps`, and per model the nominal run and the training
    result (None at size 0, where the untrained models are rolled out). Jobs run
    `config.processes` at a time (each one is a sandbox child).
    """
    profile = resolve_profile(config.profile)
    nominal = _nominal_run(config.train_seed, profile.max_steps)
    jobs = [(size, kind) for size in config.sizes for kind in MODELS]
    with ThreadPoolExecutor(max_workers=config.processes) as pool:
        futures = {
            (size, kind): pool.submit(
                _train_and_drive if size else _drive_untrained,
                *((kind, demos[:size]) if size else (kind,)), config,
                code if kind == "structured" else None, nominal)
            for size, kind in jobs
        }
        rows = []
        for size in config.sizes:
            row: dict[str, Any] = {"demos": size,
                                   "steps": sum(len(d.actions) for d in demos[:size])}
            for kind in MODELS:
                row[kind] = futures[(size, kind)].result()
            rows.append(row)
            if log is not None:
                eas = {kind: row[kind]["nominal"].eas for kind in MODELS}
                log(f"{size:>3} demos, {row['steps']:>5} steps: structured "
                    f"{eas['structured']:5.1f}, mlp {eas['mlp']:5.1f}")
    return rows


def steps_to_target(rows: Sequence[dict[str, Any]], kind: str,
                    target: float = TARGET_EAS) -> int | None:
    """Demonstration steps of the smallest size whose nominal EAS reaches `target`."""
    for row in rows:
        if row[kind]["nominal"].eas >= target:
            return int(row["steps"])
    return None


def _condition_stats(results: Sequence[Any]) -> dict[str, dict[str, float]]:
    """Per condition: mean EAS, completion rate, off-road seconds, n (from suite results)."""
    from interpretrt.carracing.suite import summarise

    return {row["condition"]: {"eas": row["mean_eas"], "completion_rate": row["completion_rate"],
                               "off_track_s": row["mean_off_track_s"], "n": row["n"]}
            for row in summarise(results)}


def evaluate_pair(artifacts: dict[str, bytes], config: LearnConfig, log: Log | None = None
                  ) -> tuple[dict[str, dict[str, dict[str, float]]], dict[str, dict[str, list]]]:
    """Both models over the suite's conditions: (model -> condition -> stats, model ->
    condition -> every run's EAS)."""
    from interpretrt.carracing.suite import evaluate_artifact, suite_runs

    runs = suite_runs(config.train_seed, resolve_profile(config.profile))
    stats, per_run = {}, {}
    for kind in MODELS:
        started = time.perf_counter()
        results = evaluate_artifact(artifacts[kind], runs, processes=config.processes)
        stats[kind] = _condition_stats(results)
        per_run[kind] = {}
        for result in results:
            per_run[kind].setdefault(result.spec.condition, []).append(result.eas)
        if log is not None:
            log(f"suite ({len(runs)} runs) for {kind}: {time.perf_counter() - started:.1f} s")
    return stats, per_run


def _noise_mean(stats: dict[str, dict[str, float]]) -> float:
    return (stats["noise_low"]["eas"] + stats["noise_high"]["eas"]) / 2.0


def bar_verdict(conditions: dict[str, dict[str, float]],
                steps: dict[str, int | None]) -> dict[str, Any]:
    """Whether the paper's bar is met: the differences and a yes/no per part."""
    differences = {name: conditions[name]["structured"] - conditions[name]["mlp"]
                   for name in ("unseen", "edge")}
    differences["noise"] = (
        (conditions["noise_low"]["structured"] + conditions["noise_high"]["structured"]) / 2.0
        - (conditions["noise_low"]["mlp"] + conditions["noise_high"]["mlp"]) / 2.0
    )
    robust = {name: differences[name] >= MARGIN for name in BAR_CONDITIONS}
    s, m = steps["structured"], steps["mlp"]
    # Reaching the target at all when the MLP never does counts as using fewer demonstrations.
    steps_ratio = None if s is None or m is None else s / m
    fewer = s is not None and (m is None or s <= STEPS_RATIO * m)
    return {"margin": MARGIN, "differences": differences, "robust": robust,
            "steps_ratio": steps_ratio, "fewer_demonstrations": fewer,
            "met": all(robust.values()) and fewer}


def _sign_flips(result: Any, forms: dict[str, str]) -> list[str]:
    """Scalar parameters whose learned sign differs from their initial sign.

    A parameter that merely shrank to about zero (under a tenth of its initial size) is not
    counted: it switched its term off rather than turned it round. Nor is one the code reads only
    through abs, softplus, exp or a square (`forms`, from `param_forms.parameter_forms`): its
    stored sign does nothing, so it cannot push the other way.
    """
    from interpretrt.policy.param_forms import is_sign_free

    flips = []
    for name, before in result.initial_params.items():
        after = result.learned_params.get(name)
        if not (isinstance(before, float) and isinstance(after, float)):
            continue
        if is_sign_free(forms.get(name)):
            continue
        if before * after < 0 and abs(after) >= 0.1 * abs(before):
            flips.append(name)
    return flips


def _structure_report(structure: Any, config: LearnConfig, learned: Any) -> dict[str, Any]:
    """The structure's part of the report: notes, stored and used values, sign flips."""
    from interpretrt.policy.param_forms import parameter_forms
    from interpretrt.policy.summary import effective_params

    forms = parameter_forms(structure.code)
    return {"variant": config.variant, "notes": list(structure.notes),
            "unmapped": list(structure.unmapped),
            "initial_params": learned.initial_params,
            "learned_params": learned.learned_params,
            # what the code computes with: softplus(-3.2) = 0.04 for a magnitude
            "initial_values": effective_params(learned.initial_params, forms),
            "learned_values": effective_params(learned.learned_params, forms),
            "sign_flips": _sign_flips(learned, forms)}


def run_learn(config: LearnConfig, log: Log | None = None) -> dict[str, Any]:
    """The whole benchmark; returns the JSON object `interpret bench learn --json` prints."""
    started = time.perf_counter()
    timings: dict[str, float] = {}
    specs = curriculum(config.train_seed, config.seed, count=max(config.sizes),
                       max_steps=config.demo_max_steps)
    demos = drive_curriculum(specs, config.train_seed, processes=config.processes)
    timings["demonstrations_s"] = time.perf_counter() - started
    structure = build_structure(config)
    mark = time.perf_counter()
    rows = learning_curve(demos, config, structure.code, log)
    timings["learning_curve_s"] = time.perf_counter() - mark
    full = rows[-1]
    mark = time.perf_counter()
    stats, per_run = evaluate_pair({kind: full[kind]["result"].artifact for kind in MODELS},
                                   config, log)
    timings["suite_s"] = time.perf_counter() - mark
    conditions = {name: {kind: stats[kind][name]["eas"] for kind in MODELS}
                  for name in stats["mlp"]}
    steps = {kind: steps_to_target(rows, kind) for kind in MODELS}
    # The same figure over trained sizes only: size 0 credits the instructions alone.
    trained_rows = [row for row in rows if row["demos"] > 0]
    steps_trained = {kind: steps_to_target(trained_rows, kind) for kind in MODELS}
    timings["total_s"] = time.perf_counter() - started
    learned = full["structured"]["result"]
    return {
        "conditions": conditions,
        "demo_steps_to_45": steps,
        "demo_steps_to_45_trained": steps_trained,
        "bar": {**bar_verdict(conditions, steps), **bar_intervals(per_run, MARGIN)},
        "details": stats,
        "curve": [{"demos": row["demos"], "steps": row["steps"],
                   **{kind: row[kind]["nominal"].eas for kind in MODELS},
                   **{f"{kind}_off_track_s": row[kind]["nominal"].off_track_s
                      for kind in MODELS}}
                  for row in rows],
        "n_batches_kept": {kind: [row[kind].get("n_batches") for row in rows] for kind in MODELS},
        "demonstrations": [{**spec.to_dict(), "steps": len(demo.actions),
                            "eas": float(demo.metrics["eas"]) if demo.metrics else None}
                           for spec, demo in zip(specs, demos, strict=True)],
        "structure": _structure_report(structure, config, learned),
        "config": config.to_dict(),
        "timings": timings,
    }
