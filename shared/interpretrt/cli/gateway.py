"""Gateway commands: `interpret gateway` (serve the public API), `interpret demo` (the teaching
loop, headless), `interpret bench load` (read latency and job throughput, 34 participants)."""

from __future__ import annotations

from typing import Annotated

import typer

_URL_HELP = "The gateway of a running system (`interpret up`); started here if none answers."
_KEY_HELP = "The experimenter key (default: INTERPRET_GATEWAY_EXPERIMENTER_KEY or the dev key)."


def _default_key() -> str:
    from interpretrt.gateway.settings import GatewaySettings

    return GatewaySettings().experimenter_key


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add the gateway commands to the `interpret` app and its `bench` group."""

    @app.command()
    def gateway() -> None:
        """Serve the public REST API (settings from INTERPRET_GATEWAY_*)."""
        from interpretrt.gateway.__main__ import main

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
        read_rounds: Annotated[int, typer.Option(min=1, max=100)] = 10,
        think: Annotated[float, typer.Option(min=0, max=10, help="Seconds each participant "
                                             "waits between reads (0: saturation).")] = 0.5,
        wave: Annotated[int, typer.Option(min=0, max=34, help="Train-and-tests submitted at "
                                          "once for the throughput figure.")] = 4,
        max_seconds: Annotated[float, typer.Option(min=10, max=1800)] = 300.0,
        as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    ) -> None:
        """p50/p95 of the read endpoints and job throughput with 34 simulated participants."""
        from interpretrt.bench.load import LoadOptions, run_bench

        options = LoadOptions(url=url, experimenter_key=key or _default_key(),
                              participants=participants, read_rounds=read_rounds,
                              think_s=think, wave=wave,
                              max_seconds=max_seconds)
        raise typer.Exit(run_bench(options, as_json=as_json))
