"""Entry point of the `interpret` command.

Each topic module (``simulation``, ``restructure``, ``policy``, ``system``, ``gateway``,
``learning``) owns its commands and adds them with ``register(app, bench)``; ``bench`` is the
``interpret bench ...`` group. Topic modules import heavy libraries (torch, gymnasium) inside
their commands so that ``--help`` is fast.
"""

from __future__ import annotations

import importlib
from importlib.metadata import PackageNotFoundError, version
from typing import Annotated

import typer

from interpretrt.settings_check import refusal_exits

#: The distribution `pip` installs (pyproject's name).
DISTRIBUTION = "interpret-rt"

TOPIC_MODULES = (
    "simulation", "restructure", "policy", "system", "gateway", "learning", "analysis", "study",
    "export",
)

app = typer.Typer(
    name="interpret",
    help="InterPReT: teach a driving agent from instructions and demonstrations.",
    no_args_is_help=True,
    add_completion=False,
)
bench = typer.Typer(
    help="Benchmarks: each prints its figures against a baseline from the same run.",
    no_args_is_help=True,
)
app.add_typer(bench, name="bench")


def _print_version(asked: bool) -> None:
    if asked:
        try:
            print(f"interpret {version(DISTRIBUTION)}")
        except PackageNotFoundError:  # run from a checkout that was never installed
            print("interpret (not installed: no version)")
        raise typer.Exit()


@app.callback()
def _options(
    show_version: Annotated[bool, typer.Option("--version", callback=_print_version,
                                               is_eager=True, help="Print the version.")] = False,
) -> None:
    """InterPReT: teach a driving agent from instructions and demonstrations."""


def _register_topics() -> None:
    for name in TOPIC_MODULES:
        try:
            module = importlib.import_module(f"interpretrt.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"interpretrt.cli.{name}":
                continue  # topic not built yet in this checkout
            raise
        module.register(app, bench)


_register_topics()


def main() -> None:
    # A settings class that refuses its INTERPRET_* variables ends the command with a sentence
    # per variable (exit code 2), not a traceback.
    with refusal_exits():
        app()
