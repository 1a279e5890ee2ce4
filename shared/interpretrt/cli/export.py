"""`interpret export --study ID`: download a study's demonstrations as a Minari dataset zip.

The gateway builds the zip as it streams (`GET /api/v1/admin/studies/{id}/export/
demonstrations.zip`, the experimenter key); this command writes it to a `.part` file beside
`--out` with a progress bar on stderr and renames it when the last byte is in, so a broken
download never leaves a file that looks whole. Every failure (no gateway, a refused key, no such
study, a stream cut off) is one sentence on stderr and exit code 1.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, NoReturn

import typer

EXIT_ERROR = 1
DEFAULT_GATEWAY = "http://127.0.0.1:8000"
KEY_VARIABLE = "INTERPRET_GATEWAY_EXPERIMENTER_KEY"
#: Seconds to wait for the gateway to connect and for each chunk: a chunk is one replayed
#: demonstration, under a second even on a loaded machine.
TIMEOUT_S = 120.0


class ExportFailed(RuntimeError):
    """The download did not produce the zip; the message says why and what to do."""


def register(app: typer.Typer, bench: typer.Typer) -> None:
    app.command("export")(export_command)


def export_url(gateway_url: str, study_id: int) -> str:
    return f"{gateway_url.rstrip('/')}/api/v1/admin/studies/{study_id}/export/demonstrations.zip"


def _refusal(status: int, message: str, study_id: int, gateway_url: str) -> str:
    if status in (401, 403):
        return (f"the gateway at {gateway_url} refused the experimenter key (HTTP {status}: "
                f"{message}); pass --key or set {KEY_VARIABLE}")
    if status == 404:
        return f"the gateway at {gateway_url} has no study {study_id} ({message})"
    return f"the gateway at {gateway_url} refused the export (HTTP {status}: {message})"


def _error_message(body: bytes) -> str:
    import json

    try:
        return str(json.loads(body)["error"]["message"])
    except (ValueError, KeyError, TypeError):
        return body[:200].decode("utf-8", "replace")


def download(study_id: int, gateway_url: str, key: str, out: Path, used: bool | None,
             *, show_progress: bool = True) -> int:
    """Stream the study's zip into `out`; returns its size in bytes.

    Raises:
        ExportFailed: the gateway did not answer, refused, or cut the stream off.
    """
    import httpx
    from rich.console import Console
    from rich.progress import DownloadColumn, Progress, TimeElapsedColumn, TransferSpeedColumn

    params = {} if used is None else {"used": "true" if used else "false"}
    partial = out.with_name(out.name + ".part")
    written = 0
    try:
        with httpx.stream("GET", export_url(gateway_url, study_id), params=params,
                          headers={"Authorization": f"Bearer {key}"},
                          timeout=TIMEOUT_S) as response:
            if response.status_code != 200:
                raise ExportFailed(_refusal(response.status_code,
                                            _error_message(response.read()), study_id,
                                            gateway_url))
            # The zip streams as it is built, so its size is not known ahead: the bar counts
            # bytes and pulses.
            with Progress(*Progress.get_default_columns()[:2], DownloadColumn(),
                          TransferSpeedColumn(), TimeElapsedColumn(),
                          console=Console(stderr=True), disable=not show_progress) as bar, \
                    partial.open("wb") as handle:
                task = bar.add_task(f"study {study_id}", total=None)
                for chunk in response.iter_bytes():
                    handle.write(chunk)
                    written += len(chunk)
                    bar.update(task, completed=written)
    except httpx.TransportError as exc:
        partial.unlink(missing_ok=True)
        if written:
            raise ExportFailed(f"the download from {gateway_url} broke off after {written} "
                               f"bytes ({exc}); run the command again") from None
        raise ExportFailed(f"the gateway at {gateway_url} does not answer ({exc}); start the "
                           "system (`interpret up`) or pass --url") from None
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    partial.replace(out)
    return written


def _default_key() -> str:
    from interpretrt.study_simulation.system import DEVELOPMENT_KEY

    return os.environ.get(KEY_VARIABLE) or DEVELOPMENT_KEY


def _fail(message: str) -> NoReturn:
    from rich.console import Console

    Console(stderr=True).print(f"[red]Cannot export:[/red] {message}", highlight=False)
    raise typer.Exit(EXIT_ERROR)


def export_command(
    study: Annotated[int, typer.Option("--study", min=1, help="The study's id.")],
    out: Annotated[Path | None, typer.Option(help="Where the zip goes (default: "
                                             "./study-<id>-demonstrations.zip).")] = None,
    used: Annotated[bool | None, typer.Option(
        "--used/--unused", help="Only the demonstrations marked used, or only those set "
        "aside (default: all).")] = None,
    url: Annotated[str, typer.Option(help="The running gateway (`interpret up`).")]
    = DEFAULT_GATEWAY,
    key: Annotated[str | None, typer.Option(help=f"The experimenter key (default: "
                                            f"{KEY_VARIABLE}, else the development key).")]
    = None,
    no_progress: Annotated[bool, typer.Option("--no-progress", help="No progress bar.")]
    = False,
) -> None:
    """Download a study's demonstrations as a Minari dataset zip (unzip it under
    MINARI_DATASETS_PATH, then minari.load_dataset("interpretrt/study-<id>-v0"))."""
    from rich.console import Console

    target = out if out is not None else Path.cwd() / f"study-{study}-demonstrations.zip"
    if target.is_dir():
        _fail(f"--out {target} is a folder; give the zip's file name")
    try:
        size = download(study, url, key or _default_key(), target, used,
                        show_progress=not no_progress)
    except ExportFailed as exc:
        _fail(str(exc))
    except OSError as exc:
        _fail(f"cannot write {target}: {exc}")
    Console(stderr=True).print(f"Wrote {target} ({size} bytes).", highlight=False)
