"""`interpret analyze SOURCE`: the paper's statistical analysis of a study's tidy data.

SOURCE is a directory or a .zip holding participants.csv, evaluation_runs.csv and trials.csv
(the study export). Writes report.html and results.csv into --out; with --json prints exactly
one JSON object (the result, or {"error": ...} with exit code 1) and nothing else on stdout,
otherwise a table of the hypotheses. pandas, scipy and statsmodels are imported inside the
command so `interpret --help` stays fast.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated, Any, NoReturn

import typer

from interpretrt.analysis.options import (
    DEFAULT_ALPHA,
    DEFAULT_OUTLIER_SD,
    DEFAULT_SUS_MARGIN,
    DEFAULT_TOST_BOUND,
)

EXIT_ERROR = 1
DEFAULT_TITLE = "InterPReT study analysis"
DEFAULT_GATEWAY = "http://127.0.0.1:8000"


def register(app: typer.Typer, bench: typer.Typer) -> None:
    app.command("analyze")(analyze_command)


def load_source(source: str, gateway_url: str = DEFAULT_GATEWAY,
                key: str | None = None) -> Any:
    """The study's tidy data from SOURCE: a directory or a .zip of the CSVs, or a study id,
    whose analysis input the running gateway exports (`/admin/studies/{id}/export/
    analysis.zip`, the experimenter key)."""
    from interpretrt.analysis.study_data import load_study_data

    if not source.isdigit() or Path(source).exists():
        return load_study_data(Path(source))
    return load_study_data(fetch_study_zip(int(source), gateway_url, key))


def fetch_study_zip(study_id: int, gateway_url: str, key: str | None) -> Path:
    """Download study `study_id`'s analysis.zip into a temporary file; `AnalysisInputError`
    saying what went wrong (no gateway, a refused key, no such study)."""
    import tempfile

    import httpx

    from interpretrt.analysis.errors import AnalysisInputError

    if key is None:
        from interpretrt.gateway.settings import GatewaySettings

        key = GatewaySettings().experimenter_key.get_secret_value()
    url = f"{gateway_url.rstrip('/')}/api/v1/admin/studies/{study_id}/export/analysis.zip"
    try:
        response = httpx.get(url, headers={"Authorization": f"Bearer {key}"}, timeout=300.0)
    except httpx.HTTPError as exc:
        raise AnalysisInputError(f"study {study_id}", f"the gateway at {gateway_url} does not "
                                 f"answer ({exc}); start the system (`interpret up`) or pass "
                                 "--gateway-url") from None
    if response.status_code != 200:
        try:
            message = response.json()["error"]["message"]
        except (ValueError, KeyError, TypeError):
            message = response.text[:200]
        raise AnalysisInputError(f"study {study_id}", "the gateway refused its export (HTTP "
                                 f"{response.status_code}): {message}")
    with tempfile.NamedTemporaryFile(prefix=f"study-{study_id}-", suffix=".zip",
                                     delete=False) as handle:
        handle.write(response.content)
    return Path(handle.name)


def analyze_command(
    source: Annotated[str, typer.Argument(help="A directory or .zip holding participants.csv, "
                                               "evaluation_runs.csv and trials.csv, or the "
                                               "id of a study on the running gateway.")],
    out: Annotated[Path | None, typer.Option(
        "--out", help="Directory for report.html and results.csv (default: "
                      "./<source name>-analysis).")] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    alpha: Annotated[float, typer.Option(help="Significance level of every test.")]
    = DEFAULT_ALPHA,
    tost_bound: Annotated[float, typer.Option(help="Equivalence bounds ± of the nominal "
                                                   "TOST, in average-speed units.")]
    = DEFAULT_TOST_BOUND,
    sus_margin: Annotated[float, typer.Option(help="Non-inferiority margin of H6, in points "
                                                   "of the 0-40 SUS sum.")]
    = DEFAULT_SUS_MARGIN,
    outlier_sd: Annotated[float, typer.Option(help="Exclude complete participants whose "
                                                   "nominal speed is more than this many SD "
                                                   "from the pooled mean.")]
    = DEFAULT_OUTLIER_SD,
    title: Annotated[str, typer.Option(help="Title of the report.")] = DEFAULT_TITLE,
    gateway_url: Annotated[str, typer.Option(help="The running gateway, when SOURCE is a "
                                                  "study id.")] = DEFAULT_GATEWAY,
    key: Annotated[str | None, typer.Option(help="The experimenter key (default: "
                                                 "INTERPRET_GATEWAY_EXPERIMENTER_KEY).")]
    = None,
) -> None:
    """Run the study's statistical analysis (H1-H6) and write an HTML report and a CSV."""
    from rich.console import Console

    from interpretrt.analysis.errors import AnalysisInputError
    from interpretrt.analysis.options import AnalysisOptions

    err = Console(stderr=True)
    try:
        options = AnalysisOptions(alpha=alpha, outlier_sd=outlier_sd, tost_bound=tost_bound,
                                  sus_margin=sus_margin)
    except ValueError as exc:
        _fail(as_json, err, f"Bad option: {exc}")
    try:
        data = load_source(source, gateway_url, key)
    except AnalysisInputError as exc:
        _fail(as_json, err, f"Cannot analyse: {exc}")

    from interpretrt.analysis.pipeline import run_analysis

    name = f"study-{source}" if source.isdigit() else Path(source).stem or "study"
    out_dir = out if out is not None else Path.cwd() / f"{name}-analysis"
    try:
        result = run_analysis(data, out_dir, options, title=title, source=source)
    except OSError as exc:
        _fail(as_json, err, f"Cannot write the report into {out_dir}: {exc}")
    if as_json:
        sys.stdout.write(result.to_json() + "\n")
        return
    _print_result(Console(), result)


def _fail(as_json: bool, err: Any, message: str) -> NoReturn:
    if as_json:
        sys.stdout.write(json.dumps({"error": message}) + "\n")
    else:
        err.print(f"[red]{message}[/red]", markup=True, highlight=False)
    raise typer.Exit(EXIT_ERROR)


def _print_result(console: Any, result: Any) -> None:
    from rich.markup import escape
    from rich.table import Table

    counts = result.participants["total"]
    console.print(f"[bold]{escape(result.title)}[/bold]: {counts['analysed']} analysed, "
                  f"{counts['excluded']} excluded as outliers, {counts['withdrawn']} withdrawn, "
                  f"{counts['incomplete']} incomplete")
    for excluded in result.excluded:
        console.print(f"  not analysed: participant {excluded['participant_id']} "
                      f"({excluded['condition']}): {escape(excluded['reason'])}")
    table = Table("", "measure", "statistic", "p", "p corr.", "supported", title="Results")
    from interpretrt.analysis.results import format_p, format_stat

    rows = [*result.nominal.values(), *result.hypotheses.values(), *result.secondary.values(),
            *result.improvement.values()]
    for test in rows:
        mark = "[green]yes[/green]" if test.supported else "[red]no[/red]"
        if test.p is None:
            mark = "[yellow]no data[/yellow]"
        table.add_row(escape(test.key), escape(test.title), escape(format_stat(test)),
                      format_p(test.p), format_p(test.p_corrected), mark)
    console.print(table)
    console.print(f"report: {escape(result.report)}")
    console.print(f"results: {escape(result.results_csv)}")
