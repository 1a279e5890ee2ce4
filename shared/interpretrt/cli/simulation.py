"""The simulation topic of the `interpret` command: `interpret evaluate`, `interpret bench sim`.

Heavy imports (gymnasium, Box2D, torch) happen inside the commands so that `--help` stays fast.
"""

from __future__ import annotations

import functools
import json
from pathlib import Path
from typing import Annotated, Any, Literal

import typer

PolicyArgument = Annotated[
    str,
    typer.Argument(help="A teacher's name (e.g. 'expert') or a policy artefact file "
                   "(.safetensors)."),
]


def register(app: typer.Typer, bench: typer.Typer) -> None:
    app.command("evaluate")(evaluate_command)
    bench.command("sim")(bench_sim_command)


def evaluate_command(
    policy: PolicyArgument,
    train_seed: Annotated[int, typer.Option(help="Seed of the training (seen) track.")] = 0,
    profile: Annotated[Literal["paper", "quick"], typer.Option(
        help="Suite size: paper (519 runs) or quick.")] = "paper",
    out: Annotated[Path | None, typer.Option(help="Write the per-run table to FILE.csv or "
                                             "FILE.parquet.")] = None,
    processes: Annotated[int, typer.Option(min=1, help="Worker processes (one per core).")] = 2,
) -> None:
    """Run a policy over the evaluation suite and print the summary per condition."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

    from interpretrt.carracing.suite import suite_runs, summarise, write_results

    console = Console()
    if out is not None and out.suffix not in (".csv", ".parquet"):
        raise typer.BadParameter("give a file ending in .csv or .parquet", param_hint="--out")
    try:
        runs = suite_runs(train_seed, profile)
    except ValueError as error:
        raise typer.BadParameter(str(error)) from error
    runner = _runner(policy)
    with Progress("[progress.description]{task.description}", BarColumn(),
                  MofNCompleteColumn(), TimeElapsedColumn(), console=console) as bar:
        task = bar.add_task(f"evaluating {policy}", total=len(runs))
        results = runner(runs, processes, lambda n: bar.advance(task, n))
    _print_summary(console, summarise(results), train_seed, profile)
    if out is not None:
        write_results(results, out)
        console.print(f"wrote {len(results)} runs to {out}")


def _runner(policy: str) -> Any:
    """A function (runs, processes, progress) -> results for a teacher name or artefact file."""
    from interpretrt.carracing.suite import batch_teachers, evaluate, teacher_batch_policy

    teachers = batch_teachers()
    if policy in teachers:
        factory = functools.partial(teacher_batch_policy, policy)
        return lambda runs, processes, progress: evaluate(
            factory, runs, processes=processes, progress=progress)
    path = Path(policy)
    if not path.is_file():
        raise typer.BadParameter(
            f"{policy!r} is neither a teacher ({', '.join(teachers)}) nor a file",
            param_hint="POLICY")
    try:
        from interpretrt.carracing.suite import evaluate_artifact
        from interpretrt.policy import sandbox  # noqa: F401  (checks the runtime is installed)
    except ImportError as error:
        raise typer.BadParameter(
            f"this installation cannot load policy artefacts ({error}); give a teacher name",
            param_hint="POLICY") from error
    artifact = path.read_bytes()
    return lambda runs, processes, progress: evaluate_artifact(
        artifact, runs, processes=processes, progress=progress)


def _print_summary(console: Any, summary: list[dict[str, Any]], seed: int, profile: str) -> None:
    from rich.table import Table

    table = Table(title=f"Evaluation suite (train seed {seed}, profile {profile})")
    for column in ("condition", "n", "mean EAS", "std EAS", "completed", "off track (s)"):
        table.add_column(column, justify="left" if column == "condition" else "right")
    for row in summary:
        table.add_row(row["condition"], str(row["n"]), f"{row['mean_eas']:.2f}",
                      f"{row['std_eas']:.2f}", f"{100 * row['completion_rate']:.0f}%",
                      f"{row['mean_off_track_s']:.2f}")
    console.print(table)


def bench_sim_command(
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    quick: Annotated[bool, typer.Option(help="Short timings and the quick suite.")] = False,
    processes: Annotated[int, typer.Option(min=1, help="Suite worker processes.")] = 2,
) -> None:
    """Steps per second of stock CarRacing-v3 and ours, their ratio, and the suite's wall time."""
    from interpretrt.bench.sim import run_sim_bench

    result = run_sim_bench(quick=quick, processes=processes)
    if as_json:
        typer.echo(json.dumps(result.to_dict()))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title="Simulator benchmark (physics frames of 1/50 s)")
    table.add_column("measure")
    table.add_column("value", justify="right")
    table.add_row("stock CarRacing-v3, frames/s (1 core)", f"{result.stock_steps_per_s:,.0f}")
    table.add_row("ours, frames/s (1 core)", f"{result.steps_per_s:,.0f}")
    table.add_row("ratio ours / stock", f"{result.ratio:.1f}x")
    table.add_row(f"suite ({result.suite_profile}) rollouts", str(result.suite_rollouts))
    table.add_row(f"suite wall time, {result.processes} processes (s)",
                  f"{result.suite_seconds:.2f}")
    table.add_row("suite frames/s (all processes)", f"{result.suite_frames_per_s:,.0f}")
    table.add_row("suite worker CPU time (s)", f"{result.suite_cpu_seconds:.2f}")
    Console().print(table)
