"""System commands: `interpret up`, `interpret worker --queue ...`, `interpret reconcile`."""

from __future__ import annotations

import enum
import os
import sys
from pathlib import Path
from typing import Annotated

import typer

from interpretrt.jobs.queues import QUEUES

#: The queues a worker can consume, as a choice `--help` lists.
# misc: an Enum whose members come from a table; mypy wants them spelt out
QueueName = enum.Enum("QueueName", {name: name for name in QUEUES}, type=str)  # type: ignore[misc]  # above


def register(app: typer.Typer, bench: typer.Typer) -> None:
    """Add the system commands to the `interpret` app."""

    @app.command()
    def up(
        data_dir: Annotated[Path | None, typer.Option(help="Where the SQLite database, "
                                                     "demonstrations and logs go.")] = None,
        workers_per_queue: Annotated[int | None, typer.Option(min=1, max=16)] = None,
        no_gateway: Annotated[bool, typer.Option("--no-gateway",
                                                 help="Leave the gateway out.")] = False,
        host: Annotated[str | None, typer.Option(help="Address every service binds to "
                                                 "(default 127.0.0.1).")] = None,
        port: Annotated[int | None, typer.Option(min=0, max=65535, help="The gateway's port "
                                                 "(default 8000).")] = None,
    ) -> None:
        """Run the whole system as local processes (no Docker) until Ctrl-C."""
        from interpretrt.launcher.settings import LauncherSettings
        from interpretrt.launcher.stack import run_stack

        overrides: dict[str, object] = {}
        if data_dir is not None:
            overrides["data_dir"] = data_dir
        if workers_per_queue is not None:
            overrides["workers_per_queue"] = workers_per_queue
        if no_gateway:
            overrides["gateway"] = False
        if host is not None:
            overrides["host"] = host
        if port is not None:
            overrides["gateway_port"] = port
        settings = LauncherSettings(**overrides)  # type: ignore[arg-type]  # pydantic checks them
        raise typer.Exit(run_stack(settings, say=lambda line: print(line, flush=True)))

    @app.command()
    def worker(
        queue: Annotated[QueueName, typer.Option(help="The queue to consume.")],
        name: Annotated[str | None, typer.Option(help="Node name (default: the queue).")] = None,
        concurrency: Annotated[int, typer.Option(min=1, max=64)] = 1,
    ) -> None:
        """Run one Celery worker on one queue (replaces this process)."""
        from interpretrt.launcher.stack import worker_argv

        argv = worker_argv(queue.value, name or queue.value, concurrency)
        sys.stdout.flush()
        os.execv(argv[0], argv)

    @app.command()
    def reconcile(
        loop: Annotated[bool, typer.Option("--loop",
                                           help="Keep reconciling until Ctrl-C.")] = False,
    ) -> None:
        """Find jobs whose worker died or whose message was lost, and send them again."""
        if loop:
            from interpretrt.jobs.reconciler import main

            main()
            return
        from interpretrt.jobs.context import JobContext
        from interpretrt.jobs.reconciler import reconcile_once

        context = JobContext.create()
        try:
            report = reconcile_once(context)
        finally:
            context.close()
        for job_id, action in report.actions.items():
            print(f"{job_id}: {action}")
        print(f"{len(report.resent)} job(s) sent again")

    @app.command("settings")
    def settings_table() -> None:
        """Print every part's INTERPRET_* settings as the Markdown of docs/configuration.md."""
        from interpretrt.launcher.settings_catalog import render_markdown

        print(render_markdown())
