"""`interpret study ...`: running a study end to end; today `interpret study simulate`.

`simulate` runs scripted layperson participants through the whole protocol over the REST API,
concurrently, then analyses the study's export (see `interpretrt.study_simulation`). With
`--json` stdout holds exactly one JSON object and the progress goes to stderr. Heavy imports
happen inside the command so `interpret --help` stays fast.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Annotated

import typer

study = typer.Typer(help="Run a study end to end.", no_args_is_help=True)


def register(app: typer.Typer, bench: typer.Typer) -> None:
    app.add_typer(study, name="study")
    study.command("simulate")(simulate_command)


def simulate_command(
    participants: Annotated[int, typer.Option(min=1, max=500, help="Participants who take "
                                              "part (the paper: 34); the server assigns half "
                                              "to each condition.")] = 34,
    quick: Annotated[bool, typer.Option("--quick", help="A practice gate of one pass in 3 "
                                        "laps, fewer trials, the quick evaluation suite: a "
                                        "test run in minutes.")] = False,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    seed: Annotated[int, typer.Option(help="Seeds the participants' profiles and the study's "
                                      "assignment.")] = 0,
    workers_per_queue: Annotated[int, typer.Option(min=1, max=16, help="Celery workers per "
                                                   "queue of the system started here.")] = 2,
    decline: Annotated[int, typer.Option(min=0, max=100, help="Extra participants who "
                                         "decline the consent form (withdrawn, not "
                                         "analysed).")] = 0,
    gateway_url: Annotated[str | None, typer.Option(help="Use this running system instead of "
                                                    "starting one.")] = None,
    experimenter_key: Annotated[str | None, typer.Option(help="The experimenter key (default: "
                                                         "INTERPRET_GATEWAY_EXPERIMENTER_KEY, "
                                                         "else the development key).")] = None,
    out: Annotated[Path | None, typer.Option(help="Where analysis.zip, store.json, "
                                             "simulation.json and the analysis go (default: "
                                             "var/study-simulation-<time>).")] = None,
    arrival_spread: Annotated[float, typer.Option(min=0.0, help="Seconds over which the "
                                                  "participants arrive.")] = 10.0,
    job_timeout: Annotated[float, typer.Option(min=1.0, help="Seconds one train-and-test may "
                                               "take, queue included.")] = 1800.0,
    evaluation_timeout: Annotated[float | None, typer.Option(
        min=1.0, help="Seconds from the last submission to every evaluation finished "
        "(default: 2 h quick, 12 h paper).")] = None,
    train_batches: Annotated[int | None, typer.Option(
        min=1, help="Behaviour-cloning batches per training of the system started here "
        "(default: the paper's 800; tests lower it).")] = None,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="No progress bars, only "
                                              "the phase lines.")] = False,
) -> None:
    """Simulate the paper's study with scripted participants, then analyse it."""
    from interpretrt.study_simulation.runner import SimulationOptions
    from interpretrt.study_simulation.session import Timeouts
    from interpretrt.study_simulation.simulate import simulate
    from interpretrt.study_simulation.system import DEVELOPMENT_KEY

    key = experimenter_key or os.environ.get("INTERPRET_GATEWAY_EXPERIMENTER_KEY") \
        or DEVELOPMENT_KEY
    evaluations = evaluation_timeout or (7200.0 if quick else 43200.0)
    options = SimulationOptions(
        participants=participants, quick=quick, seed=seed,
        workers_per_queue=workers_per_queue, gateway_url=gateway_url, experimenter_key=key,
        decliners=decline,
        out_dir=out or Path("var") / f"study-simulation-{time.strftime('%Y%m%d-%H%M%S')}",
        arrival_spread_s=arrival_spread, live_progress=not no_progress,
        train_batches=train_batches,
        timeouts=Timeouts(job_s=job_timeout, bonus_s=evaluations, evaluations_s=evaluations))
    raise typer.Exit(simulate(options, as_json=as_json))
