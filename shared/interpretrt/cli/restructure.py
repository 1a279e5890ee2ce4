"""`interpret restructure`: turn instructions into a policy structure and show its verdict.

Prints the four sections, the instructions that mapped to nothing, and whether the code passed the
validator and the sandboxed checks; exits with 1 when the structure was refused.
`--variant feature_layer` asks for only a feature layer (`RacecarFeatures`, the feature-MLP
variant), checked with `kind="feature_mlp"`. `interpret bench restructure-load`: participants
pressing Train together against a slow LLM, with a solo and then a threaded restructure worker.
"""

from __future__ import annotations

import json
from typing import Annotated, Any, Literal

import typer


def register(app: typer.Typer, bench: typer.Typer) -> None:
    app.command("restructure")(restructure_command)
    bench.command("restructure-load")(bench_restructure_load_command)


def bench_restructure_load_command(
    participants: Annotated[int, typer.Option(min=2, max=64, help="Participants who press "
                                              "Train at once.")] = 20,
    llm_delay: Annotated[float, typer.Option(min=0.1, max=600, help="Seconds the loopback LLM "
                                             "takes to answer each call.")] = 3.0,
    concurrency: Annotated[int, typer.Option(min=2, max=64, help="Jobs at once of the threaded "
                                             "worker (the solo worker is the baseline).")] = 20,
) -> None:
    """Participants pressing Train together against a slow LLM: their wait for a structure
    with one solo restructure worker, then with one threaded worker, and the ratio."""
    from interpretrt.bench.restructure_load import (
        RestructureLoadOptions,
        report,
        run_restructure_load,
    )

    options = RestructureLoadOptions(participants=participants, llm_delay_s=llm_delay,
                                     concurrency=concurrency)
    phases = run_restructure_load(options, say=lambda line: print(line, flush=True))
    for line in report(phases, options):
        print(line)


def restructure_command(
    instructions: Annotated[list[str] | None, typer.Argument(
        help="Instructions, each in quotes, e.g. \"slow down before turns\".")] = None,
    provider: Annotated[Literal["offline", "openai"] | None, typer.Option(
        help="offline (built in, the default) or openai (INTERPRET_LLM_* settings).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    no_cache: Annotated[bool, typer.Option("--no-cache", help="Ask again even if cached.")
                        ] = False,
    variant: Annotated[Literal["structure", "feature_layer"], typer.Option(
        help="structure (a whole policy) or feature_layer (only a feature layer for the "
             "feature-engineered MLP).")] = "structure",
) -> None:
    """Restructure the policy from instructions (none: the fixed structure)."""
    from rich.console import Console

    from interpretrt.restructurer.errors import RestructureFailed
    from interpretrt.restructurer.pipeline import restructure

    console = Console(stderr=as_json)
    texts = list(instructions or [])
    try:
        with console.status("restructuring...") as status:
            result = restructure(texts, provider, use_cache=False if no_cache else None,
                                 progress=lambda n: status.update(f"receiving reply: {n} chars"),
                                 variant=variant)
    except RestructureFailed as exc:
        if as_json:
            typer.echo(json.dumps({"ok": False, "error": str(exc), "attempts": exc.attempts}))
        else:
            console.print(f"[bold red]Refused:[/] {exc}")
        raise typer.Exit(1) from exc
    structure, report = result.structure, result.report
    if as_json:
        typer.echo(json.dumps({
            "ok": bool(report.ok), "error": report.error, "warnings": list(report.warnings),
            "cached": result.cached, "attempts": result.attempts, "variant": variant,
            "output_shape": list(getattr(report, "output_shape", None) or []),
            "structure": structure.to_dict(),
        }))
    else:
        _print(console, structure, report, result.cached, variant)
    if not report.ok:
        raise typer.Exit(1)


def _print(console: Any, structure: Any, report: Any, cached: bool,
           variant: str = "structure") -> None:
    """The four sections as panels, then the notes, the unmapped instructions and the verdict."""
    from rich.panel import Panel
    from rich.syntax import Syntax

    for title, text in (("Variables", structure.variables),
                        ("Structure Description", structure.description),
                        ("Connections", structure.connections)):
        console.print(Panel(text or "(empty)", title=f"[{title}]", title_align="left"))
    console.print(Panel(Syntax(structure.code, "python"), title="[Code]", title_align="left"))
    for note in structure.notes:
        console.print(f"[dim]- {note}[/]")
    if structure.unmapped:
        console.print("[bold yellow]Not mapped to any driving concept:[/]")
        for text in structure.unmapped:
            console.print(f"  - {text}")
    origin = f"{structure.provider}/{structure.model}" + (" (cached)" if cached else "")
    if report.ok and variant == "feature_layer":
        width = (list(getattr(report, "output_shape", None) or []) + [0, 0])[1]
        console.print(f"[bold green]Valid:[/] the feature layer passed the validator and the "
                      f"dry run; it gives {width} features to an MLP ({width} -> 80 -> 3) "
                      f"({origin}).")
    elif report.ok:
        console.print(f"[bold green]Valid:[/] the code passed the validator and the dry run "
                      f"({origin}).")
    else:
        console.print(f"[bold red]Refused:[/] {report.error}")
    for warning in report.warnings:
        console.print(f"[yellow]warning:[/] {warning}")
