"""Gateway commands: `interpret gateway` (serve the public API), `interpret demo` (the teaching
loop, headless), `interpret bench load` (a lab: reads and train-and-tests at a pace)."""

from __future__ import annotations

import os
from typing import Annotated

import typer

_URL_HELP = "The gateway of a running system (`interpret up`); started here if none answers."
_KEY_HELP = "The experimenter key (default: INTERPRET_GATEWAY_EXPERIMENTER_KEY or the dev key)."


def _default_key() -> str:
    from interpretrt.gateway.settings import GatewaySettings

    return GatewaySettings().experimenter_key.get_secret_value()


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add the gateway commands to the `interpret` app and its `bench` group."""

    @app.command()
    def gateway(
        host: Annotated[str | None, typer.Option(help="Address to bind (default: "
                                                 "INTERPRET_GATEWAY_HOST, 127.0.0.1).")] = None,
        port: Annotated[int | None, typer.Option(min=0, max=65535, help="Port (default: "
                                                 "INTERPRET_GATEWAY_PORT, 8000).")] = None,
    ) -> None:
        """Serve the public REST API and the web UI (settings from INTERPRET_GATEWAY_*)."""
        from interpretrt.gateway.__main__ import main

        # The options win over the environment: pydantic-settings reads them from there.
        if host is not None:
            os.environ["INTERPRET_GATEWAY_HOST"] = host
        if port is not None:
            os.environ["INTERPRET_GATEWAY_PORT"] = str(port)
        main()

    @app.command()
    def demo(
        url: Annotated[str, typer.Option(help=_URL_HELP)] = "http://127.0.0.1:8000",
        key: Annotated[str | None, typer.Option(help=_KEY_HELP)] = None,
        rounds: Annotated[int, typer.Option(min=1, max=3, help="Rounds of the loop.")] = 3,
        profile: Annotated[str, typer.Option(help="Evaluation suite profile: quick or paper.")]
        = "quick",
        no_start: Annotated[bool, typer.Option("--no-start", help="Fail instead of starting a "
                                               "system when none answers.")] = False,
    ) -> None:
        """Teach two agents (InterPReT and the MLP baseline) with scripted teachers, via REST."""
        from interpretrt.demo.runner import DemoOptions, run_demo

        if profile not in ("quick", "paper"):
            raise typer.BadParameter("use 'quick' or 'paper'", param_hint="--profile")
        options = DemoOptions(url=url, experimenter_key=key or _default_key(), rounds=rounds,
                              profile=profile, start_system=not no_start)
        raise typer.Exit(run_demo(options))

    @bench.command("load")
    def load(
        url: Annotated[str, typer.Option(help=_URL_HELP)] = "http://127.0.0.1:8000",
        key: Annotated[str | None, typer.Option(help=_KEY_HELP)] = None,
        participants: Annotated[int, typer.Option(min=1, max=200)] = 34,
        think: Annotated[str, typer.Option(help="Seconds a participant spends on a page before "
                                           "the next, LOW-HIGH.")] = "0.5-1",
        pace: Annotated[list[str] | None, typer.Option(
            help="Pace of train-and-tests, repeatable: study (every 2-4 min each), stress "
                 "(every 30-60 s).")] = None,
        duration: Annotated[float, typer.Option(min=5, max=3600, help="Seconds of load per "
                                                "pace.")] = 180.0,
        idle: Annotated[float, typer.Option(min=0, max=600, help="Seconds of reads on idle "
                                            "workers first (the baseline).")] = 30.0,
        calibration_jobs: Annotated[int, typer.Option(min=0, max=20, help="Train-and-tests "
                                                      "run alone to measure one's cost.")] = 3,
        drain: Annotated[float, typer.Option(min=10, max=3600, help="Seconds to follow the "
                                             "jobs still running after a pace.")] = 300.0,
        wait_goal: Annotated[float, typer.Option(min=1, help="Job-start p95 goal (s), also "
                                                 "the wait the core estimate is for.")]
        = 30.0,
        read_goal: Annotated[float, typer.Option(min=1, help="Reads p95 goal (ms).")] = 100.0,
        workers_per_queue: Annotated[int, typer.Option(min=1, max=16, help="For a system "
                                                       "started here.")] = 2,
        train_batches: Annotated[int | None, typer.Option(min=1, help="Cut training short in "
                                                          "a system started here (default: "
                                                          "the paper's 800).")] = None,
        compare_nice: Annotated[int | None, typer.Option(
            min=-20, max=19, help="Run the first pace once more, first, with the workers at "
            "this CPU priority (nice), for an A/B in one run.")] = None,
        no_start: Annotated[bool, typer.Option("--no-start", help="Fail instead of starting a "
                                               "system when none answers.")] = False,
        as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    ) -> None:
        """A lab's load: participants reading pages and pressing train-and-test at a pace."""
        from interpretrt.bench.load import PACES, LoadOptions, parse_range, run_bench

        paces = tuple(pace or ("study", "stress"))
        unknown = [name for name in paces if name not in PACES]
        if unknown:
            raise typer.BadParameter(f"unknown pace {unknown[0]!r}; use "
                                     f"{' or '.join(PACES)}", param_hint="--pace")
        try:
            think_s = parse_range(think, "--think")
        except ValueError as error:
            raise typer.BadParameter(str(error), param_hint="--think") from None
        options = LoadOptions(url=url, experimenter_key=key or _default_key(),
                              participants=participants, think_s=think_s, idle_s=idle,
                              calibration_jobs=calibration_jobs, paces=paces,
                              duration_s=duration, drain_s=drain, wait_goal_s=wait_goal,
                              read_goal_ms=read_goal, workers_per_queue=workers_per_queue,
                              train_batches=train_batches, compare_nice=compare_nice,
                              start_system=not no_start)
        raise typer.Exit(run_bench(options, as_json=as_json))
