"""What a simulated study prints: the paper-style table of the analysis, a summary of what the
participants did, and the timings — or the one JSON object of `--json`.

The JSON object is the analysis result's own (`participants`, `excluded`, `hypotheses`,
`report`, ...) with two additions: `timings` (total and per phase, and per participant step)
and `simulation` (the study, the options, and every participant's outcome).
"""

from __future__ import annotations

import statistics
from datetime import datetime
from typing import Any

from rich.markup import escape
from rich.table import Table

from interpretrt.study_simulation.session import Outcome

LABELS = {"interpret": "InterPReT", "baseline": "baseline"}


def _figures(values: list[float]) -> dict[str, float]:
    return {"n": len(values), "mean_s": round(statistics.fmean(values), 1),
            "median_s": round(statistics.median(values), 1), "max_s": round(max(values), 1)}


def _seconds_between(row: dict[str, Any], start: str, end: str) -> float | None:
    if not row.get(start) or not row.get(end):
        return None
    return (datetime.fromisoformat(row[end]) - datetime.fromisoformat(row[start])).total_seconds()


def timings_block(phases: dict[str, float], outcomes: list[Outcome], total_s: float,
                  evaluations: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """Total and phase seconds; per participant step; the train-and-test stages and the
    evaluation jobs (queued -> started, started -> finished) as the jobs report them."""
    steps: dict[str, list[float]] = {}
    for outcome in outcomes:
        for name, seconds in outcome.seconds.items():
            steps.setdefault(name, []).append(seconds)
    stages: dict[str, list[float]] = {}
    for outcome in outcomes:
        for job in outcome.job_stages:
            for name, seconds in job.items():
                stages.setdefault(name, []).append(seconds)
    tests = [seconds for outcome in outcomes for seconds in outcome.test_seconds]
    block: dict[str, Any] = {
        "total_s": round(total_s, 1), "phases": phases,
        "participant_steps": {name: _figures(values) for name, values in steps.items()},
        "train_and_test_stages": {name: _figures(values) for name, values in stages.items()},
        "test_drives": _figures(tests) if tests else None}
    waits = [w for row in evaluations or [] if (w := _seconds_between(row, "created_at",
                                                                      "started_at")) is not None]
    runs = [r for row in evaluations or [] if (r := _seconds_between(row, "started_at",
                                                                     "finished_at")) is not None]
    block["evaluation_jobs"] = {"queued": _figures(waits) if waits else None,
                                "running": _figures(runs) if runs else None}
    return block


def simulation_block(study: dict[str, Any], options: dict[str, Any], outcomes: list[Outcome],
                     failures: list[str], files: dict[str, str | None]) -> dict[str, Any]:
    return {"study_id": study.get("id"), "study_name": study.get("name"),
            "enrolled": study.get("participants_per_condition"), "options": options,
            "files": files, "failures": failures,
            "outcomes": [outcome.to_dict() for outcome in outcomes]}


def _mean_sd(values: list[float]) -> str:
    if not values:
        return "—"
    if len(values) == 1:
        return f"{values[0]:.1f}"
    return f"{statistics.fmean(values):.1f} ({statistics.stdev(values):.1f})"


def participants_table(outcomes: list[Outcome]) -> Table:
    """Per condition, what the simulated participants did: means (SD)."""
    table = Table(title="What the simulated participants did (mean (SD) per participant)")
    for column in ("condition", "done", "withdrawn", "failed", "jobs failed", "retried",
                   "practice laps",
                   "trials", "demos kept", "steps used", "tests", "submitted AS", "bonus"):
        table.add_column(column, justify="left" if column == "condition" else "right")
    for condition in LABELS:
        group = [o for o in outcomes if o.condition == condition]
        done = [o for o in group if o.stage == "done"]
        submitted = [o.trials[o.submitted_trial - 1] for o in done
                     if o.submitted_trial and len(o.trials) >= o.submitted_trial]
        table.add_row(
            LABELS[condition], str(len(done)), str(sum(o.stage == "withdrawn" for o in group)),
            str(sum(o.error is not None for o in group)),
            str(sum(o.failed_jobs for o in group)),
            str(sum(len(o.retried_requests) for o in group)),
            _mean_sd([float(o.practice_attempts) for o in done]),
            _mean_sd([float(len(o.trials)) for o in done]),
            _mean_sd([float(o.demonstrations - o.discarded) for o in done]),
            _mean_sd([float(o.demo_steps_used) for o in done]),
            _mean_sd([float(o.tested_count) for o in done]),
            _mean_sd([float(v) for v in submitted if v is not None]),
            _mean_sd([o.bonus for o in done if o.bonus is not None]))
    return table


def _group(test: dict[str, Any], name: str) -> str:
    stats = (test.get("groups") or {}).get(name) or {}
    if stats.get("mean") is None:
        return "—"
    sd = f" ({stats['sd']:.2f})" if stats.get("sd") is not None else ""
    return f"{stats['mean']:.2f}{sd}"


def _p(value: float | None) -> str:
    if value is None:
        return "—"
    return "< 0.001" if value < 0.001 else f"{value:.4f}"


def _statistic(test: dict[str, Any]) -> str:
    if test.get("statistic") is None:
        return "—"
    df = f"({test['df']:.2f})" if test.get("df") is not None else ""
    return f"{test.get('statistic_name') or ''}{df} = {test['statistic']:.3f}"


def _estimate(test: dict[str, Any]) -> str:
    estimate = test.get("estimate")
    if estimate is None:
        return "—"
    se = f" ± {test['se']:.2f}" if test.get("se") is not None else ""
    return f"{estimate:+.2f}{se}"


def paper_table(result: dict[str, Any]) -> Table:
    """The analysis as the paper reports it: per test the groups' M (SD), the effect, the
    statistic, p (and Holm–Šidák's for H2–H4) and whether the claim is supported."""
    table = Table(title="The study's analysis: InterPReT vs the MLP baseline, M (SD)")
    for column in ("", "measure", "InterPReT", "baseline", "effect", "statistic", "p",
                   "p corr.", "supported"):
        table.add_column(column, justify="right" if column in ("p", "p corr.") else "left")
    rows = [*result.get("nominal", {}).values(), *result.get("hypotheses", {}).values(),
            *result.get("secondary", {}).values(), *result.get("improvement", {}).values()]
    for test in rows:
        verdict = ("[yellow]no data[/yellow]" if test.get("p") is None else
                   "[green]yes[/green]" if test.get("supported") else "[red]no[/red]")
        table.add_row(escape(str(test.get("key", ""))), escape(str(test.get("title", ""))),
                      _group(test, "interpret"), _group(test, "baseline"), _estimate(test),
                      escape(_statistic(test)), _p(test.get("p")), _p(test.get("p_corrected")),
                      verdict)
    return table


def timings_table(timings: dict[str, Any]) -> Table:
    table = Table(title=f"Timings (total {timings['total_s']:.0f} s)")
    table.add_column("phase")
    table.add_column("seconds", justify="right")
    for name, seconds in timings["phases"].items():
        table.add_row(name.removesuffix("_s").replace("_", " "), f"{seconds:.1f}")
    for group, label in (("participant_steps", "per participant"),
                         ("train_and_test_stages", "train-and-test stage")):
        for name, figures in timings[group].items():
            table.add_row(f"  {label}: {name}",
                          f"mean {figures['mean_s']:.1f}, max {figures['max_s']:.1f}")
    singles = {"test drive (request)": timings.get("test_drives"),
               **{f"evaluation job {k}": v for k, v in timings["evaluation_jobs"].items()}}
    for label, figures in singles.items():
        if figures:
            table.add_row(f"  {label}", f"mean {figures['mean_s']:.1f}, max "
                          f"{figures['max_s']:.1f} (n {figures['n']})")
    return table
