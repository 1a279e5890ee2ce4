"""`interpret bench learn`: the structure against the MLP on the same imperfect demonstrations.

Prints one JSON object with `--json` (see `interpretrt.bench.learn` and docs/benchmarks.md), a
rich table otherwise. Heavy imports happen inside the command so `interpret --help` stays fast.
"""

from __future__ import annotations

import json
import sys
from typing import Annotated, Any

import typer

EXIT_ERROR = 1


def register(app: typer.Typer, bench: typer.Typer) -> None:
    bench.command("learn")(bench_learn_command)
    bench.command("finetune")(bench_finetune_command)


def bench_learn_command(
    train_seed: Annotated[int, typer.Option(help="Seed of the training track.")] = 0,
    seed: Annotated[int, typer.Option(help="Seeds the demonstration curriculum and the "
                                           "training's batch order.")] = 0,
    init_seed: Annotated[int, typer.Option(help="Seeds the MLP's initialisation.")] = 0,
    profile: Annotated[str, typer.Option(help="Suite profile: quick, check (12 unseen, 10 edge, "
                                              "3 per noise level), paper, or micro (one short "
                                              "run per condition, for tests).")] = "quick",
    instructions: Annotated[list[str] | None, typer.Option(
        "--instructions", help="An instruction for the restructurer (repeatable); default: the "
                               "three of the issue.")] = None,
    sizes: Annotated[str, typer.Option(
        help="Comma-separated curriculum sizes (numbers of demonstrations; 0 = untrained) to "
             "train at.")] = "0,1,2,3,4,6,8,12",
    n_batches: Annotated[int, typer.Option(help="Behaviour-cloning batches (the paper: "
                                                "800).")] = 800,
    step_scale: Annotated[str, typer.Option(help="none (the paper's Adam) or init (each "
                                                 "parameter's step scaled by its initial "
                                                 "size).")] = "none",
    keep_best: Annotated[bool, typer.Option(help="Keep the weights with the lowest loss on a "
                                                 "fixed sample.")] = False,
    stop_on_eas: Annotated[bool, typer.Option(help="Stop on driving score: train for 1/4, 1/2 "
                                                   "and all of the batches, keep the best "
                                                   "nominal EAS.")] = False,
    variant: Annotated[str, typer.Option(help="offline (the restructurer's structure) or a "
                                              "prototype of interpretrt.bench.learn_structures."
                                         )] = "offline",
    demonstrator: Annotated[str, typer.Option(help="curriculum (the scripted layperson "
                                                   "profiles) or a teacher that drives every "
                                                   "demonstration, e.g. gamepad.")] = "curriculum",
    recipe: Annotated[str, typer.Option(help="The structure's training: paper, anchor, holdout "
                                             "or intent (anchor + holdout); the MLP always "
                                             "gets the paper's.")] = "paper",
    anchor_base: Annotated[float, typer.Option(help="Prior anchor of a plain instruction "
                                                    "(anchor, intent).")] = 10.0,
    demo_max_steps: Annotated[int, typer.Option(help="Cut every demonstration at this many "
                                                     "steps.")] = 1000,
    processes: Annotated[int, typer.Option(help="Worker processes (cores).")] = 2,
    finetune: Annotated[bool, typer.Option(help="Also fine-tune the structure trained on the "
                                                "whole curriculum in the simulator, as the "
                                                "trainer does (InterPReT+), and report it as "
                                                "'finetuned'.")] = False,
    finetune_budget_s: Annotated[float, typer.Option(help="The fine-tuning's wall-clock budget "
                                                          "(the trainer's: 40).")] = 40.0,
    finetune_guard: Annotated[int, typer.Option(help="Noisy drives on the training track (own "
                                                     "noise seeds) a fine-tuned candidate must "
                                                     "not do worse on than the trained values; "
                                                     "0: no guard (the trainer's).")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Train a structure and the MLP on scripted layperson demonstrations and compare their EAS."""
    from rich.console import Console

    from interpretrt.bench.learn import DEFAULT_INSTRUCTIONS, LearnConfig, run_learn

    err = Console(stderr=True)
    try:
        size_list = tuple(int(part) for part in sizes.split(",") if part.strip())
        config = LearnConfig(
            train_seed=train_seed, seed=seed, init_seed=init_seed, profile=profile,
            instructions=tuple(instructions or DEFAULT_INSTRUCTIONS), sizes=size_list,
            n_batches=n_batches, step_scale=step_scale, keep_best=keep_best,
            stop_on_eas=stop_on_eas, variant=variant, demo_max_steps=demo_max_steps,
            processes=processes, demonstrator=demonstrator, recipe=recipe,
            anchor_base=anchor_base, finetune=finetune, finetune_budget_s=finetune_budget_s,
            finetune_guard=finetune_guard,
        )
    except ValueError as exc:
        err.print(f"[red]Bad option: {exc}[/red]")
        raise typer.Exit(EXIT_ERROR) from None
    _run_and_report(run_learn, config, _print_report, as_json, err)


def _run_and_report(run: Any, config: Any, print_report: Any, as_json: bool,
                    err: Any) -> None:
    """Run a learning benchmark, its progress on `err` (a stderr console); the report on
    stdout as JSON or as tables."""
    from rich.console import Console

    log = None if as_json else (lambda line: err.print(f"[dim]{line}[/dim]"))
    try:
        report = run(config, log=log)
    except (ValueError, KeyError) as exc:
        err.print(f"[red]The benchmark could not run: {exc}[/red]")
        raise typer.Exit(EXIT_ERROR) from None
    if as_json:
        sys.stdout.write(json.dumps(report) + "\n")
    else:
        print_report(Console(), report)


def _fmt(value: float | None, digits: int = 1) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def _steps(value: int | None) -> str:
    return "never (within the curriculum)" if value is None else f"{value:,}"


def _interval(bar: dict[str, Any], name: str) -> str:
    interval = bar["ci95"][name]
    return "too few runs" if interval is None else f"{interval[0]:+.1f} .. {interval[1]:+.1f}"


def _verdict(bar: dict[str, Any], name: str) -> str:
    verdict = "met" if bar["robust"][name] else "not met"
    return verdict if bar["settled"][name] else f"{verdict} (unsettled)"


def _print_report(console: Any, report: dict[str, Any]) -> None:
    from rich.table import Table

    bar = report["bar"]
    table = Table(title="EAS per condition (the structure against the MLP, same demonstrations)")
    for column in ("condition", "structured", "mlp", "difference", "95% interval", "bar (≥ 8)"):
        table.add_column(column, justify="left" if column == "condition" else "right")
    diffs = bar["differences"]
    for name, pair in report["conditions"].items():
        difference = pair["structured"] - pair["mlp"]
        interval, verdict = "", ""
        if name in ("unseen", "edge"):
            interval, verdict = _interval(bar, name), _verdict(bar, name)
        table.add_row(name, _fmt(pair["structured"]), _fmt(pair["mlp"]), f"{difference:+.1f}",
                      interval, verdict)
    table.add_row("noise (mean of both)", "", "", f"{diffs['noise']:+.1f}",
                  _interval(bar, "noise"), _verdict(bar, "noise"))
    console.print(table)
    if not all(bar["settled"].values()):
        console.print("[dim]Unsettled: the interval straddles the bar (or there are too few "
                      "runs to measure a spread); --profile paper has 470 unseen runs.[/dim]")
    steps = report["demo_steps_to_45"]
    ratio = bar["steps_ratio"]
    console.print(
        f"Demonstration steps to a nominal EAS of 45: structured {_steps(steps['structured'])}, "
        f"mlp {_steps(steps['mlp'])}" + (f" (ratio {ratio:.2f})" if ratio is not None else "")
        + (" — fewer: met" if bar["fewer_demonstrations"] else " — fewer: not met"))
    trained = report["demo_steps_to_45_trained"]
    console.print(f"  counting trained models only: structured "
                  f"{_steps(trained['structured'])}, mlp {_steps(trained['mlp'])}")
    curve = Table(title="Learning curve (nominal EAS; 0 demonstrations = untrained)")
    for column in ("demos", "steps", "structured", "mlp"):
        curve.add_column(column, justify="right")
    for row in report["curve"]:
        curve.add_row(str(row["demos"]), str(row["steps"]), _fmt(row["structured"]),
                      _fmt(row["mlp"]))
    console.print(curve)
    _print_intent(console, report)
    flips = report["structure"]["sign_flips"]
    if flips:
        console.print(f"[yellow]Learned sign flips in the structure: {', '.join(flips)}[/yellow]")
    verdict = "[bold green]met[/bold green]" if bar["met"] else "[bold red]not met[/bold red]"
    console.print(f"The paper's bar: {verdict}. Took {report['timings']['total_s']:.0f} s.")


def _print_intent(console: Any, report: dict[str, Any]) -> None:
    """Issue #13's view: the structure untrained, trained (all / half the steps), the MLP."""
    from rich.table import Table

    intent = report["intent"]
    table = Table(title=f"The structure before and after training (half = "
                        f"{intent['half_demos']} demonstrations, {intent['half_steps']} of "
                        f"{intent['full_steps']} steps), beside the MLP on all of them")
    tuned = report.get("finetune")
    columns = ["condition", "untrained", "trained", "trained (half)", "mlp", "half - mlp",
               "beyond nominal gap"]
    if tuned:
        columns[4:4] = ["fine-tuned", "gain"]
    for column in columns:
        table.add_column(column, justify="left" if column == "condition" else "right")
    for name, row in report["models"].items():
        margin = intent["margins"].get(name)
        beyond = intent["beyond_nominal"].get(name)
        cells = [name, _fmt(row["untrained"]), _fmt(row["structured"]),
                 _fmt(row["structured_half"]), _fmt(row["mlp"]),
                 "" if margin is None else f"{margin:+.1f}",
                 "" if beyond is None else f"{beyond:+.1f}"]
        if tuned:
            cells[4:4] = [_fmt(row["finetuned"]), f"{tuned['gain'][name]:+.1f}"]
        table.add_row(*cells)
    console.print(table)
    if tuned:
        search = tuned["search"]
        console.print(
            f"Fine-tuning: {search['evaluations']} candidates in {search['seconds']:.1f} s; "
            "fine-tuned - mlp: " + ", ".join(f"{k} {v:+.1f}" for k, v in tuned["margins"].items())
            + f"; never worse than trained: "
            f"{'yes' if tuned['never_worse_than_trained'] else 'no'}, than the prior: "
            f"{'yes' if tuned['never_worse_than_prior'] else 'no'}.")
    locks = intent["edge_deadlocks"]
    console.print(
        f"Never worse than the prior: {'yes' if intent['never_worse'] else 'no'}; edge starts "
        f"that never got going: " + ", ".join(f"{k} {v}" for k, v in locks.items())
        + f"; margin >= {intent['margin']:.0f} in every condition: "
        + ("yes" if intent["margin_met"] else "no")
        + f". Issue #13's bar: {'met' if intent['met'] else 'not met'}.")


def bench_finetune_command(
    train_seed: Annotated[int, typer.Option(help="Seed of the training track.")] = 0,
    seed: Annotated[int, typer.Option(help="Seeds the demonstrations and the training's "
                                           "batch order.")] = 0,
    profile: Annotated[str, typer.Option(help="Suite profile: quick, check, paper or "
                                              "micro.")] = "quick",
    demonstrator: Annotated[str, typer.Option(help="curriculum (the scripted layperson "
                                                   "profiles) or a teacher that drives every "
                                                   "demonstration, e.g. gamepad.")] = "gamepad",
    demos: Annotated[int, typer.Option(help="Demonstrations to train on.")] = 12,
    recipe: Annotated[str, typer.Option(help="The structure's training: paper, anchor, "
                                             "holdout or intent (the trainer's).")] = "intent",
    n_batches: Annotated[int, typer.Option(help="Behaviour-cloning batches.")] = 800,
    budget_s: Annotated[float, typer.Option(help="The fine-tuning's wall-clock budget "
                                                 "(the trainer's: 40).")] = 40.0,
    max_evaluations: Annotated[int, typer.Option(help="Candidates the search may drive.")] = 200,
    finetune_seed: Annotated[int, typer.Option(help="Seeds CMA-ES.")] = 0,
    finetune_processes: Annotated[int, typer.Option(help="Sandbox children of the search "
                                                         "(the trainer: 1).")] = 1,
    processes: Annotated[int, typer.Option(help="Worker processes (cores) for driving, "
                                                "training and evaluating.")] = 2,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """The structure untrained, trained, fine-tuned in the simulator (InterPReT+), and the MLP,
    on conditions the fine-tuning never drives."""
    from rich.console import Console

    from interpretrt.bench.finetune import FinetuneBenchConfig, run_finetune_bench
    from interpretrt.bench.learn import LearnConfig

    err = Console(stderr=True)
    try:
        config = FinetuneBenchConfig(
            learn=LearnConfig(train_seed=train_seed, seed=seed, profile=profile,
                              sizes=(demos,), n_batches=n_batches, demonstrator=demonstrator,
                              recipe=recipe, processes=processes),
            budget_s=budget_s, max_evaluations=max_evaluations, finetune_seed=finetune_seed,
            finetune_processes=finetune_processes)
        from interpretrt.policy.finetune import FinetuneConfig

        FinetuneConfig(budget_s=budget_s, max_evaluations=max_evaluations,
                       processes=finetune_processes)  # refuses settings out of range
    except ValueError as exc:
        err.print(f"[red]Bad option: {exc}[/red]")
        raise typer.Exit(EXIT_ERROR) from None
    _run_and_report(run_finetune_bench, config, _print_finetune, as_json, err)


def _print_finetune(console: Any, report: dict[str, Any]) -> None:
    from rich.table import Table

    table = Table(title="EAS per condition: the structure untrained, trained, fine-tuned "
                        "(InterPReT+), and the MLP")
    for column in ("condition", "untrained", "trained", "fine-tuned", "mlp", "gain",
                   "fine-tuned - mlp"):
        table.add_column(column, justify="left" if column == "condition" else "right")
    for name, row in report["models"].items():
        margin = report["margins"].get(name)
        table.add_row(name, _fmt(row["untrained"]), _fmt(row["structured"]),
                      _fmt(row["finetuned"]), _fmt(row["mlp"]), f"{report['gain'][name]:+.1f}",
                      "" if margin is None else f"{margin:+.1f}")
    console.print(table)
    tuned = report["finetune"]
    console.print(f"Fine-tuning: {tuned['evaluations']} candidates in {tuned['seconds']:.1f} s, "
                  f"score on its own drives {tuned['score_before']:.1f} -> "
                  f"{tuned['score_after']:.1f}; edge starts among its starts: "
                  f"{report['held_out']['edge_starts_among_finetune_starts']}.")
    for text in tuned["messages"]:
        console.print(f"  {text}")
