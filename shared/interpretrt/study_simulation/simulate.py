"""`simulate(options, as_json)`: run the study, analyse its export, print the result.

The analysis is the project's own (`interpretrt.analysis`, what `interpret analyze` runs) on the
`analysis.zip` the gateway exports, so the simulation checks the whole path a lab would take. The
exit code is 0 only when every participant finished (or withdrew, as planned), every evaluation
succeeded and the analysis ran.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.markup import escape

from interpretrt.launcher.health import StartFailed
from interpretrt.study_simulation.client import StepFailed
from interpretrt.study_simulation.progress import StudyProgress
from interpretrt.study_simulation.report import (
    paper_table,
    participants_table,
    simulation_block,
    timings_block,
    timings_table,
)
from interpretrt.study_simulation.runner import (
    ANALYSIS_DIR,
    STORE_FILE,
    SimulationOptions,
    StudyRun,
    phase_totals,
    run_study,
)
from interpretrt.study_simulation.system import SystemUnavailable

TITLE = "Simulated InterPReT study"
RESULT_FILE = "simulation.json"


def analyse(export: Path, out_dir: Path, title: str) -> dict[str, Any]:
    """The analysis of the export, as a JSON-ready dict (report.html and results.csv written)."""
    from interpretrt.analysis.options import AnalysisOptions
    from interpretrt.analysis.pipeline import run_analysis
    from interpretrt.analysis.study_data import load_study_data

    data = load_study_data(export)
    result = run_analysis(data, out_dir, AnalysisOptions(), title=title, source=str(export))
    return dict(result.to_dict())


def _options_dict(options: SimulationOptions) -> dict[str, Any]:
    return {"participants": options.participants, "decliners": options.decliners,
            "quick": options.quick, "seed": options.seed,
            "workers_per_queue": None if options.gateway_url else options.workers_per_queue,
            "gateway_url": options.gateway_url, "train_batches": options.train_batches,
            "out_dir": str(options.out_dir.resolve())}


def _analysis_of(run: StudyRun, options: SimulationOptions,
                 progress: StudyProgress) -> tuple[dict[str, Any] | None, str | None]:
    if run.export is None:
        return None, "no analysis: the export could not be downloaded"
    from interpretrt.analysis.errors import AnalysisInputError

    began = time.perf_counter()
    try:
        result = analyse(run.export, options.out_dir / ANALYSIS_DIR, TITLE)
    except AnalysisInputError as error:
        return None, f"the analysis refused the export {run.export}: {error}"
    finally:
        run.timings["analysis_s"] = round(time.perf_counter() - began, 2)
    progress.say(f"analysis written to {result.get('report')}")
    return result, None


def simulate(options: SimulationOptions, as_json: bool = False) -> int:
    """Run everything; 0 when it all went through (see the module docstring)."""
    console = _console(as_json)
    progress = StudyProgress(console, phase_totals(options), live=options.live_progress)
    began = time.perf_counter()
    try:
        run = run_study(options, progress)
    except (StepFailed, SystemUnavailable) as failure:
        return _fail(as_json, console, str(failure))
    except StartFailed as failure:
        return _fail(as_json, console, f"the system did not start: {failure}")
    analysis, error = _analysis_of(run, options, progress)
    if error:
        run.failures.append(error)
    timings = timings_block(run.timings, run.outcomes, time.perf_counter() - began,
                            run.evaluations)
    files = {"export": str(run.export) if run.export else None,
             "store": str(options.out_dir / STORE_FILE),
             "result": str(options.out_dir / RESULT_FILE),
             "report": analysis.get("report") if analysis else None}
    block = simulation_block(run.study, _options_dict(options), run.outcomes, run.failures,
                             files)
    body = {**(analysis or {"error": error}), "timings": timings, "simulation": block}
    options.out_dir.mkdir(parents=True, exist_ok=True)
    # kept beside the export and the report, so a run printed as tables has its JSON too
    (options.out_dir / RESULT_FILE).write_text(json.dumps(body, indent=1), encoding="utf-8")
    if as_json:
        sys.stdout.write(json.dumps(body) + "\n")
    else:
        _print(console, analysis, timings, run)
    return 1 if run.failures else 0


def _console(as_json: bool) -> Console:
    """Progress to stderr under --json; a log file (not a terminal) gets wide tables."""
    stream = sys.stderr if as_json else sys.stdout
    return Console(stderr=as_json, width=None if stream.isatty() else 150)


def _fail(as_json: bool, console: Console, message: str) -> int:
    if as_json:
        sys.stdout.write(json.dumps({"error": message}) + "\n")
    console.print(f"[red]{escape(message)}[/red]")
    return 1


def _print(console: Console, analysis: dict[str, Any] | None, timings: dict[str, Any],
           run: StudyRun) -> None:
    console.print(participants_table(run.outcomes))
    if analysis is not None:
        counts = analysis.get("participants", {}).get("total", {})
        console.print(f"analysed {counts.get('analysed')}, excluded {counts.get('excluded')}, "
                      f"withdrawn {counts.get('withdrawn')}, incomplete "
                      f"{counts.get('incomplete')}", highlight=False)
        for excluded in analysis.get("excluded", []):
            console.print(f"  not analysed: participant {excluded.get('participant_id')} "
                          f"({excluded.get('condition')}): {escape(str(excluded.get('reason')))}",
                          highlight=False)
        console.print(paper_table(analysis))
        console.print(f"report: {escape(str(analysis.get('report')))}", highlight=False)
    console.print(timings_table(timings))
    for failure in run.failures:
        console.print(f"[red]failed:[/red] {escape(failure)}", highlight=False)
