"""`interpret check-structure`, `interpret train` and `interpret bench train`.

check-structure reads a `.py` file or a whole LLM reply, validates it, dry-runs it in the sandbox
and prints the verdict; it exits 2 when the structure is refused and 1 on any other error. train
behaviour-clones a structure (from a file or from instructions via the restructurer) or the MLP on
demonstrations driven by a scripted teacher, then rolls the result out once on the nominal start.
Heavy imports (torch, gymnasium) happen inside the commands so `interpret --help` stays fast.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated, Any, Literal

import typer

EXIT_REFUSED = 2
EXIT_ERROR = 1


def register(app: typer.Typer, bench: typer.Typer) -> None:
    app.command("check-structure")(check_structure_command)
    app.command("train")(train_command)
    bench.command("train")(bench_train_command)


def check_structure_command(
    file: Annotated[Path, typer.Argument(help="A .py file, or a whole LLM reply with the four "
                                              "sections.")],
    kind: Annotated[Literal["structured", "feature_mlp"], typer.Option(
        help="structured, or feature_mlp for a RacecarFeatures layer.")] = "structured",
    as_json: Annotated[bool, typer.Option("--json", help="Print the report as JSON.")] = False,
) -> None:
    """Parse, validate, dry-run and probe a structure; exit 2 if it is refused."""
    from rich.console import Console

    from interpretrt.policy.checks import StructureReport, check_structure
    from interpretrt.policy.errors import PolicyError, StructureParseError
    from interpretrt.policy.structure import parse_source

    console = Console()
    try:
        text = file.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        console.print(f"[red]Cannot read {file}: {exc}[/red]")
        raise typer.Exit(EXIT_ERROR) from None
    try:
        structure = parse_source(text)
    except StructureParseError as exc:
        report = StructureReport(ok=False, error=str(exc), stage="parse")
    else:
        try:
            report = check_structure(structure.code, kind=kind)
        except PolicyError as exc:
            console.print(f"[red]The check could not run: {exc}[/red]")
            raise typer.Exit(EXIT_ERROR) from None
    if as_json:
        typer.echo(json.dumps(report.to_dict(), indent=2))
    else:
        _print_report(console, report, file)
    if not report.ok:
        raise typer.Exit(EXIT_REFUSED)


def _print_report(console: Any, report: Any, file: Path) -> None:
    from rich.panel import Panel
    from rich.table import Table

    if not report.ok:
        console.print(Panel(f"[bold red]Refused[/bold red] at {report.stage}: {report.error}",
                            title=str(file)))
        return
    verdict = "[bold green]Accepted[/bold green]" + (
        f" with {len(report.warnings)} warning(s)" if report.warnings else "")
    console.print(Panel(f"{verdict} — call mode {report.call_mode}, output "
                        f"{tuple(report.output_shape)}", title=str(file)))
    params = Table("parameter", "initial value", "gets gradient", title="Parameters")
    for name, value in report.parameters.items():
        params.add_row(name, _short(value), "no" if name in report.params_without_grad else "yes")
    console.print(params)
    if report.probes:
        probes = Table("state", "steer", "gas", "brake", title="Probes (steer +1 = right)")
        for probe in report.probes:
            style = "yellow" if probe.warning else ""
            probes.add_row(probe.description, f"{probe.steer:+.2f}", f"{probe.gas:.2f}",
                           f"{probe.brake:.2f}", style=style)
        console.print(probes)
    for warning in report.warnings:
        console.print(f"[yellow]warning:[/yellow] {warning}")


def _short(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    text = json.dumps(value)
    return text if len(text) < 40 else text[:37] + "..."


def _demonstrations(teacher: str, n: int, track_seed: int) -> list[Any]:
    from interpretrt.carracing import TEACHERS, drive_demonstration

    if teacher not in TEACHERS:
        raise typer.BadParameter(f"unknown teacher {teacher!r}; choose one of "
                                 f"{', '.join(sorted(TEACHERS))}", param_hint="--teacher")
    return [drive_demonstration(teacher, track_seed, seed=i) for i in range(n)]


def _structure_from(structure_file: Path | None, instructions: list[str] | None,
                    model: str) -> Any:
    from interpretrt.policy.structure import parse_source

    if structure_file is not None:
        return parse_source(structure_file.read_text())
    try:
        from interpretrt.restructurer.pipeline import restructure
    except ImportError:
        raise typer.BadParameter("the restructurer is not installed; pass --structure FILE",
                                 param_hint="--instructions") from None
    # A feature MLP needs only the feature layer (the paper's third variant), not a policy.
    variant = "feature_layer" if model == "feature_mlp" else "structure"
    return restructure(list(instructions or []), variant=variant).structure


def train_command(
    structure: Annotated[Path | None, typer.Option(help="A .py file or LLM reply.")] = None,
    instructions: Annotated[list[str] | None, typer.Option(
        help="Instructions for the restructurer (repeat the option for several).")] = None,
    model: Annotated[Literal["structured", "mlp", "feature_mlp"], typer.Option(
        help="The model to train.")] = "structured",
    teacher: Annotated[str, typer.Option(help="Scripted teacher that drives the demos.")] = (
        "expert"),
    demos: Annotated[int, typer.Option(help="How many demonstrations to drive.")] = 2,
    track_seed: Annotated[int, typer.Option(help="Track of the demos and the rollout.")] = 0,
    batches: Annotated[int, typer.Option(help="Training batches (the paper: 800).")] = 800,
    seed: Annotated[int, typer.Option(help="Seed of the batch order.")] = 0,
    init_seed: Annotated[int, typer.Option(help="Seed of the MLP's initialisation.")] = 0,
    step_scale: Annotated[Literal["none", "init"], typer.Option(
        help="none (the paper) or init.")] = "none",
    keep_best: Annotated[bool, typer.Option(help="Keep the best checkpoint.")] = False,
    rollout: Annotated[bool, typer.Option(help="Roll out once on the nominal start.")] = True,
    out: Annotated[Path | None, typer.Option(help="Write the .safetensors artefact here.")] = None,
) -> None:
    """Train a structure or the MLP on teacher demonstrations, and roll it out once."""
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from interpretrt.carracing.start import NOMINAL_START
    from interpretrt.policy.artifact import load_artifact
    from interpretrt.policy.drives import drive_in_sandbox
    from interpretrt.policy.errors import CodeRejected, PolicyError
    from interpretrt.policy.sandbox import SandboxLimits
    from interpretrt.policy.summary import summarize_artifact
    from interpretrt.policy.training import BCConfig, train

    console = Console()
    code, sections = None, None
    if model != "mlp":
        if structure is None and not instructions:
            console.print("No --structure or --instructions: training the fixed structure "
                          "(the offline restructurer with no instructions).")
        parsed = _structure_from(structure, instructions, model)
        code, sections = parsed.code, parsed.to_dict()
    with console.status(f"Driving {demos} demonstration(s) with the {teacher} teacher..."):
        demonstrations = _demonstrations(teacher, demos, track_seed)
    steps = sum(len(d.actions) for d in demonstrations)
    console.print(f"{len(demonstrations)} demonstration(s), {steps} steps.")
    config = BCConfig(n_batches=batches, seed=seed, init_seed=init_seed, step_scale=step_scale,
                      keep_best=keep_best)
    try:
        with Progress(TextColumn("training"), BarColumn(), TextColumn("{task.completed}/"
                      "{task.total}"), TextColumn("loss {task.fields[loss]:.4f}"),
                      TimeElapsedColumn(), console=console) as bar:
            task = bar.add_task("train", total=batches, loss=float("nan"))
            result = train(model, demonstrations, config, code=code, sections=sections,
                           progress=lambda b, loss: bar.update(task, completed=b, loss=loss),
                           progress_every=max(1, batches // 100))
    except PolicyError as exc:
        console.print(f"[red]{exc}[/red]")
        raise typer.Exit(EXIT_REFUSED if isinstance(exc, CodeRejected) else EXIT_ERROR) from None
    tail = ", ".join(f"{value:.4f}" for value in result.loss_curve[-5:])
    console.print(f"Trained in {result.seconds:.2f} s; last losses: {tail}")
    if result.step_note:
        console.print(f"[dim]The training step could not be compiled ({result.step_note}); it "
                      f"ran with eager autograd: the same result, more slowly.[/dim]")
    for note in result.notes:
        console.print(f"[yellow]note:[/yellow] {note}")
    if out is not None:
        out.write_bytes(result.artifact)
        console.print(f"Wrote {out}")
    summary = summarize_artifact(load_artifact(result.artifact))
    console.print(summary.text)
    for flip in summary.sign_flips:
        console.print(f"[yellow]sign flip:[/yellow] {flip.message}")
    for note in summary.notes:
        console.print(f"[yellow]note:[/yellow] {note}")
    if rollout:
        with console.status("Rolling out on the nominal start (in the sandbox)..."):
            metrics = drive_in_sandbox(
                result.artifact, track_seed, NOMINAL_START,
                limits=SandboxLimits(cpu_seconds=120, wall_seconds=300)).metrics
        console.print(f"Nominal rollout: EAS {metrics.get('eas', float('nan')):.1f}, progress "
                      f"{metrics.get('progress', 0):.0f}/1000, off track "
                      f"{metrics.get('off_track_s', 0):.1f} s")


def bench_train_command(
    as_json: Annotated[bool, typer.Option("--json", help="Print the figures as JSON.")] = False,
    repeats: Annotated[int, typer.Option(min=1, help="Time each model's 800 batches this many "
                                         "times (interleaved); report the fastest.")] = 3,
) -> None:
    """800 batches: structure vs MLP vs a per-sample Python loop, and the offline restructurer."""
    from interpretrt.bench.train import run_train_bench

    figures = run_train_bench(repeats=repeats)
    if as_json:
        typer.echo(json.dumps(figures, indent=2))
        return
    from rich.console import Console
    from rich.table import Table

    console = Console()
    console.print(train_headline(figures))
    table = Table("measure", "value", title="every figure (--json prints them as one object)")
    for key, value in figures.items():
        table.add_row(key, f"{value:.4g}" if isinstance(value, float) else str(value))
    console.print(table)


def train_headline(figures: dict[str, Any]) -> Any:
    """The comparisons the bench is for, against their goals, in one small table."""
    from rich.table import Table

    def verdict(ok: bool) -> str:
        return "[green]meets[/green]" if ok else "[red]misses[/red]"

    table = Table("", "time (CPU, one core)", "baseline, same run", "goal",
                  title="interpret bench train: 800 batches of 512")
    for kind, label in (("structured", "structure"), ("mlp", "MLP")):
        seconds = figures[f"{kind}_s"]
        step = figures[f"{kind}_step"]
        if step == "compiled":
            step = f"compiled step, {figures[f'{kind}_compile_s']:.2f} s of it compiling"
        table.add_row(f"{label} ({step})", f"{seconds:.2f} s",
                      f"eager autograd {figures[f'{kind}_eager_s']:.2f} s "
                      f"({figures[f'{kind}_compiled_speedup']:.2f}x)",
                      f"< 1 s: {verdict(seconds < 1.0)}")
    table.add_row("per-sample loop (naive)", f"{figures['naive_s']:.0f} s",
                  f"structure {figures['speedup']:.0f}x faster",
                  f">= 100x: {verdict(figures['speedup'] >= 100)}")
    offline = figures.get("offline_restructure_s")
    if offline is not None:
        table.add_row("offline restructure, warm", f"{offline * 1000:.1f} ms", "",
                      f"< 1 s: {verdict(offline < 1.0)}")
    return table
