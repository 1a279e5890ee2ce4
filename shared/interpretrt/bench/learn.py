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
from typing import TYPE_CHECKING, Any

from interpretrt.bench.learn_curriculum import DEFAULT_SIZES, curriculum, drive_curriculum
from interpretrt.bench.learn_stats import bar_intervals

if TYPE_CHECKING:
    from interpretrt.demonstration import Demonstration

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
#: Every model the suite evaluates: the structure untrained (its restructured values), trained
#: on the whole curriculum and on at most half its steps, and the MLP on the whole curriculum.
SUITE_MODELS = ("untrained", "structured", "structured_half", "mlp")
#: With `LearnConfig.finetune`: the structure trained on the whole curriculum, then fine-tuned.
FINETUNED = "finetuned"
#: Issue #13's bar: the structure's margin over the MLP in each robustness condition, with at
#: most `HALF_SHARE` of the MLP's demonstration steps.
INTENT_MARGIN = 10.0
HALF_SHARE = 0.5
INTENT_CONDITIONS = ("unseen", "edge", "noise_low", "noise_high")
#: An edge start whose run covers less progress than this (of 1000 a lap) never got going.
DEADLOCK_PROGRESS = 10.0
#: The training time budget in the bench (see `LearnConfig.bc_config`).
BENCH_TIME_BUDGET_S = 300.0
#: How the structure is trained (the MLP always gets the paper's recipe): `intent.RECIPES`,
#: repeated here so that reading the options needs no torch.
RECIPES = ("paper", "anchor", "holdout", "intent")

Log = Callable[[str], None]


def micro_profile(max_steps: int = 120) -> Any:
    """One run per condition, each cut at `max_steps`: for tests of the benchmark's plumbing."""
    from interpretrt.carracing.suite_conditions import SuiteProfile

    return SuiteProfile(name="micro", unseen_tracks=1, starts_per_track=1, edge_starts=1,
                        noise_runs=1, max_steps=max_steps)


def resolve_profile(name: str) -> Any:
    """`quick`, `paper` (the suite's profiles), `check` or `micro` (see `check_profile`,
    `micro_profile`)."""
    from interpretrt.carracing.suite_conditions import get_profile

    if name == "micro":
        return micro_profile()
    if name == "check":
        return check_profile()
    return get_profile(name)


def check_profile() -> Any:
    """Between quick and paper: 12 unseen runs, 10 edge starts (two of each kind, standing
    still included), 3 runs per noise level, full cutoff."""
    from interpretrt.carracing.suite_conditions import SuiteProfile

    return SuiteProfile(name="check", unseen_tracks=3, starts_per_track=4, edge_starts=10,
                        noise_runs=3)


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
    demonstrator: str = "curriculum"
    """`curriculum` (the scripted layperson profiles) or one teacher that drives every
    demonstration, e.g. `gamepad` (not of the structures' family: docs/teachers.md)."""
    recipe: str = "paper"
    """The structure's training: `paper`, `anchor` (prior anchor), `holdout` (held-out segments,
    best checkpoint kept) or `intent` (both). The MLP always gets the paper's recipe."""
    anchor_base: float = 10.0
    """The anchor of a plain instruction (`intent.anchor_strength`'s base, `intent.BASE_ANCHOR`),
    for the anchor and intent recipes."""
    finetune: bool = False
    """Also fine-tune the structure trained on the whole curriculum as the trainer does
    (InterPReT+, `bench.finetune.finetune_trained`) and evaluate it as `finetuned`."""
    finetune_budget_s: float = 40.0
    """The fine-tuning's wall-clock budget (the trainer's default)."""
    finetune_max_evaluations: int = 200
    """Candidates the fine-tuning may drive (the trainer's default)."""
    finetune_guard: int = 0
    """Noisy drives of the fine-tuning's noise guard (`FinetuneConfig.guard_drives`); 0: none."""

    def __post_init__(self) -> None:
        if not self.sizes or any(int(s) < 0 for s in self.sizes) or max(self.sizes) < 1:
            raise ValueError(f"sizes must be demonstration counts (0 = untrained) with at least "
                             f"one positive, got {self.sizes}")
        self.sizes = tuple(sorted({int(s) for s in self.sizes}))
        if not self.instructions:
            raise ValueError("give at least one instruction (the structure is built from them)")
        if self.processes < 1:
            raise ValueError(f"processes must be at least 1, got {self.processes}")
        if self.recipe not in RECIPES:
            raise ValueError(f"recipe must be one of {', '.join(RECIPES)}, not {self.recipe!r}")
        if not self.anchor_base >= 0:
            raise ValueError(f"anchor_base must be 0 or more, got {self.anchor_base}")
        if self.finetune:
            self.search_config()  # refuses a budget or a count out of range

    def search_config(self) -> Any:
        """The fine-tuning's settings: the trainer's, with this run's budget (one child)."""
        from interpretrt.bench.finetune import search_config

        return search_config(self.finetune_budget_s, self.finetune_max_evaluations,
                             guard_drives=self.finetune_guard)

    def batch_candidates(self) -> tuple[int, ...]:
        """The training lengths tried: just `n_batches`, or three with `stop_on_eas`."""
        if not self.stop_on_eas:
            return (self.n_batches,)
        return tuple(sorted({max(1, self.n_batches // 4), max(1, self.n_batches // 2),
                             self.n_batches}))

    def bc_config(self, kind: str = "mlp") -> Any:
        """The training recipe of `kind`: the paper's for the MLP, `recipe` for the structure."""
        from interpretrt.policy.intent import recipe_options
        from interpretrt.policy.training import BCConfig

        # A bench measures on a shared machine: a budget meant for a participant's wait (30 s)
        # must not stop it when the machine is loaded.
        paper = BCConfig(n_batches=self.n_batches, seed=self.seed, init_seed=self.init_seed,
                         step_scale=self.step_scale, keep_best=self.keep_best,
                         time_budget_s=BENCH_TIME_BUDGET_S)
        if kind != "structured":
            return paper
        return replace(paper, **recipe_options(self.recipe, self.instructions,
                                               self.anchor_base))

    def to_dict(self) -> dict[str, Any]:
        return {"train_seed": self.train_seed, "seed": self.seed, "init_seed": self.init_seed,
                "profile": self.profile,
                "instructions": list(self.instructions), "sizes": list(self.sizes),
                "n_batches": self.n_batches, "step_scale": self.step_scale,
                "keep_best": self.keep_best, "stop_on_eas": self.stop_on_eas,
                "variant": self.variant, "demonstrator": self.demonstrator,
                "recipe": self.recipe, "anchor_base": self.anchor_base,
                "finetune": self.finetune, "finetune_budget_s": self.finetune_budget_s,
                "finetune_max_evaluations": self.finetune_max_evaluations,
                "finetune_guard": self.finetune_guard,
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
        bc = replace(config.bc_config(kind), n_batches=n_batches)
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

    metrics = run_sandboxed(_untrained_nominal, kind, code, config.bc_config(kind).to_dict(),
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
            (size, kind): (
                pool.submit(_train_and_drive, kind, demos[:size], config,
                            code if kind == "structured" else None, nominal) if size else
                pool.submit(_drive_untrained, kind, config,
                            code if kind == "structured" else None, nominal))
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
                  ) -> tuple[dict[str, dict[str, dict[str, float]]],
                             dict[str, dict[str, list[float]]]]:
    """Every model of `artifacts` over the suite's conditions: (model -> condition -> stats,
    model -> condition -> every run's EAS)."""
    stats, per_run, _ = evaluate_models(artifacts, config, log)
    return stats, per_run


def evaluate_models(artifacts: dict[str, bytes], config: LearnConfig, log: Log | None = None
                    ) -> tuple[dict[str, dict[str, dict[str, float]]],
                               dict[str, dict[str, list[float]]],
                               dict[str, int]]:
    """`evaluate_pair` plus, per model, how many edge starts deadlocked (never got going)."""
    from interpretrt.carracing.suite import evaluate_artifact, suite_runs

    runs = suite_runs(config.train_seed, resolve_profile(config.profile))
    stats: dict[str, dict[str, dict[str, float]]] = {}
    per_run: dict[str, dict[str, list[float]]] = {}
    deadlocks: dict[str, int] = {}
    for kind, artifact in artifacts.items():
        started = time.perf_counter()
        results = evaluate_artifact(artifact, runs, processes=config.processes)
        stats[kind] = _condition_stats(results)
        per_run[kind] = {}
        for result in results:
            per_run[kind].setdefault(result.spec.condition, []).append(result.eas)
        deadlocks[kind] = sum(1 for r in results
                              if r.spec.condition == "edge" and r.progress < DEADLOCK_PROGRESS)
        if log is not None:
            log(f"suite ({len(runs)} runs) for {kind}: {time.perf_counter() - started:.1f} s")
    return stats, per_run, deadlocks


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


def half_row(rows: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    """The trained size with the most demonstration steps that is at most `HALF_SHARE` of the
    whole curriculum's (None if even one demonstration is more)."""
    total = rows[-1]["steps"]
    fitting = [row for row in rows if row["demos"] > 0 and row["steps"] <= HALF_SHARE * total]
    return fitting[-1] if fitting else None


def intent_verdict(models: dict[str, dict[str, float]], deadlocks: dict[str, int],
                   half: dict[str, Any], full: dict[str, Any]) -> dict[str, Any]:
    """Issue #13's bar, part by part.

    * `never_worse`: per condition, the trained structure (whole curriculum, and the one on at
      most half the steps) at least as fast on average as its untrained prior;
    * `edge_deadlocks`: edge starts that never got going, per model (the bar: none for the
      trained structures);
    * `margins`: structure on <= half the steps minus the MLP on all of them, per robustness
      condition (the bar: >= `INTENT_MARGIN` in each);
    * `beyond_nominal`: each condition's structure - MLP gap minus the nominal one (what the
      structure gains off the training start, over what it shows on it).
    """
    trained = ("structured", "structured_half")
    change = {kind: {name: row[kind] - row["untrained"] for name, row in models.items()}
              for kind in trained}
    never_worse = all(value >= 0 for kind in trained for value in change[kind].values())
    margins = {name: models[name]["structured_half"] - models[name]["mlp"]
               for name in INTENT_CONDITIONS}
    nominal_gap = models["nominal"]["structured"] - models["nominal"]["mlp"]
    beyond = {name: models[name]["structured"] - models[name]["mlp"] - nominal_gap
              for name in INTENT_CONDITIONS}
    share = half["steps"] / full["steps"] if full["steps"] else None
    no_deadlock = all(deadlocks.get(kind, 0) == 0 for kind in trained)
    margin_met = all(value >= INTENT_MARGIN for value in margins.values())
    return {"change_from_prior": change, "never_worse": never_worse,
            "edge_deadlocks": deadlocks, "no_edge_deadlock": no_deadlock,
            "margins": margins, "margin": INTENT_MARGIN, "margin_met": margin_met,
            "beyond_nominal": beyond, "half_steps": half["steps"], "half_demos": half["demos"],
            "half_share": share, "full_steps": full["steps"],
            "met": never_worse and no_deadlock and margin_met
            and share is not None and share <= HALF_SHARE}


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


def _finetune_report(models: dict[str, dict[str, float]], tuned: Any, held_out: dict[str, Any],
                     deadlocks: dict[str, int]) -> dict[str, Any]:
    """The fine-tuned structure's part: its gain over the trained one and margins over the MLP
    (`bench.finetune.finetune_effect`), whether it stays at least as fast as the untrained
    prior, its edge deadlocks, what the search held out and its record."""
    from interpretrt.bench.finetune import finetune_effect

    return {**finetune_effect(models, trained="structured", tuned=FINETUNED),
            "never_worse_than_prior": all(row[FINETUNED] >= row["untrained"]
                                          for row in models.values()),
            "edge_deadlocks": deadlocks[FINETUNED], "held_out": held_out,
            "search": tuned.to_dict()}


def curriculum_demos(config: LearnConfig) -> tuple[list[Any], list[Demonstration]]:
    """The benchmark's demonstrations and the curriculum they were driven from: its
    demonstrator's, on the training track, as many as the largest size asks for."""
    specs = curriculum(config.train_seed, config.seed, count=max(config.sizes),
                       max_steps=config.demo_max_steps,
                       demonstrator=None if config.demonstrator == "curriculum"
                       else config.demonstrator)
    return specs, drive_curriculum(specs, config.train_seed, processes=config.processes)


def run_learn(config: LearnConfig, log: Log | None = None) -> dict[str, Any]:
    """The whole benchmark; returns the JSON object `interpret bench learn --json` prints."""
    started = time.perf_counter()
    timings: dict[str, float] = {}
    specs, demos = curriculum_demos(config)
    timings["demonstrations_s"] = time.perf_counter() - started
    structure = build_structure(config)
    mark = time.perf_counter()
    rows = learning_curve(demos, config, structure.code, log)
    timings["learning_curve_s"] = time.perf_counter() - mark
    full = rows[-1]
    half = half_row(rows)
    mark = time.perf_counter()
    from interpretrt.policy.training import prior_artifact

    artifacts = {"untrained": prior_artifact(structure.code),
                 "structured": full["structured"]["result"].artifact,
                 "structured_half": (half or full)["structured"]["result"].artifact,
                 "mlp": full["mlp"]["result"].artifact}
    tuned = None
    if config.finetune:
        from interpretrt.bench.finetune import finetune_trained

        tuned, held_out = finetune_trained(artifacts["structured"], demos, config,
                                           config.search_config(), log)
        artifacts[FINETUNED] = tuned.artifact
        timings["finetune_s"] = time.perf_counter() - mark
        mark = time.perf_counter()
    all_stats, all_runs, deadlocks = evaluate_models(artifacts, config, log)
    stats = {kind: all_stats[kind] for kind in MODELS}
    per_run = {kind: all_runs[kind] for kind in MODELS}
    timings["suite_s"] = time.perf_counter() - mark
    conditions = {name: {kind: stats[kind][name]["eas"] for kind in MODELS}
                  for name in stats["mlp"]}
    every_model = {name: {kind: all_stats[kind][name]["eas"] for kind in artifacts}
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
        "models": every_model,
        "intent": intent_verdict(every_model, deadlocks, half or full, full),
        "finetune": None if tuned is None else _finetune_report(every_model, tuned, held_out,
                                                               deadlocks),
        "details": all_stats,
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
