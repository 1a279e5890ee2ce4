"""`run_demo(options)`: the teaching loop of the paper, headless, through the gateway.

One study, one participant per condition. Each round the scripted teachers give the InterPReT
participant new instructions (and set one aside), drive demonstrations that both participants
upload, and both train-and-test; the console shows each job's progress from its SSE stream, then
the strategy summary and the test drive's EAS. At the end each agent is tested four times,
submitted, and run through the evaluation suite, and a table compares the two conditions.

With no gateway answering at the URL, the demo starts a whole local system through the launcher
(free ports, a temporary data folder) and stops it at the end.
"""

from __future__ import annotations

import os
import tempfile
import threading
import time
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.panel import Panel
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn
from rich.table import Table

from interpretrt.demo.api import ApiFailure, GatewayApi, gateway_answers
from interpretrt.demo.plan import ROUNDS, TEST_STARTS, Demo

CONDITIONS = ("interpret", "baseline")
LABELS = {"interpret": "InterPReT", "baseline": "MLP baseline"}
SUITE_COLUMNS = ("nominal", "unseen", "edge", "noise_low", "noise_high")


@dataclass
class DemoOptions:
    url: str = "http://127.0.0.1:8000"
    experimenter_key: str = "dev-experimenter-key"
    rounds: int = len(ROUNDS)
    profile: str = "quick"
    start_system: bool = True
    #: Step limit of the four final test drives (the metric's cutoff is 1000).
    test_max_steps: int = 1000


@contextmanager
def running_system(options: DemoOptions, console: Console) -> Iterator[str]:
    """The gateway URL of a running system: the one at `options.url`, or one started here."""
    if gateway_answers(options.url):
        console.print(f"Using the system at {options.url}")
        yield options.url
        return
    if not options.start_system:
        raise SystemExit(f"no gateway answers at {options.url}: start one with `interpret up` "
                         "or leave out --no-start")
    from interpretrt.launcher.ports import free_ports
    from interpretrt.launcher.settings import LauncherSettings
    from interpretrt.launcher.stack import start_stack

    # A key prefix of its own keeps this system's jobs away from any other system's workers
    # that share the same Redis (children inherit the environment).
    os.environ.setdefault("INTERPRET_JOBS_KEY_PREFIX", f"interpret-demo-{uuid.uuid4().hex[:8]}:")
    with tempfile.TemporaryDirectory(prefix="interpret-demo-") as data:
        gateway, store, simulator = free_ports(3)
        settings = LauncherSettings(data_dir=Path(data), gateway_port=gateway, store_port=store,
                                    simulator_port=simulator)
        console.print(f"No gateway at {options.url}: starting a local system in {data}")
        stack = start_stack(settings, say=lambda line: console.print(f"  [dim]{line}[/dim]"))
        try:
            yield stack.urls["gateway"]
        finally:
            stack.stop(say=lambda line: console.print(f"  [dim]{line}[/dim]"))


def _enrol(experimenter: GatewayApi, url: str, study_id: int, condition: str) -> GatewayApi:
    enrolled = experimenter.post(f"/studies/{study_id}/participants",
                                 {"label": f"demo-{condition}", "condition": condition})
    joined = GatewayApi(url).post("/join", {"join_code": enrolled["join_code"]})
    return GatewayApi(url, joined["token"])


def _drive(demo: Demo, track_seed: int) -> bytes:
    from interpretrt.carracing.teachers import drive_demonstration

    return drive_demonstration(demo.teacher, track_seed, demo.start, seed=demo.seed,
                               max_steps=demo.max_steps).to_npz()


def _instruct(api: GatewayApi, texts: tuple[str, ...], set_aside: tuple[str, ...]) -> None:
    for text in texts:
        api.post("/instructions", {"text": text})
    for item in api.get("/instructions"):
        if item["text"] in set_aside and item["used"]:
            api.patch(f"/instructions/{item['id']}", {"used": False})


def _progress(console: Console) -> Progress:
    return Progress(TextColumn("{task.description:<14}"), BarColumn(),
                    TextColumn("{task.fields[status]}"), TimeElapsedColumn(), console=console)


def _follow_jobs(jobs: dict[str, tuple[GatewayApi, str]], console: Console) -> dict[str, Any]:
    """Stream every job's SSE events into one progress bar each; the final rows by condition."""
    finals: dict[str, Any] = {}
    with _progress(console) as progress:
        def follow(condition: str, api: GatewayApi, job_id: str) -> None:
            task = progress.add_task(LABELS[condition], total=1.0, status="queued")
            for kind, data in api.events(job_id):
                fraction = data.get("progress", data.get("fraction"))
                stage = data.get("stage") or data.get("state") or ""
                progress.update(task, completed=float(fraction or 0.0), status=stage)
                if kind == "end":
                    finals[condition] = data
                    progress.update(task, completed=1.0, status=data["state"])
        threads = [threading.Thread(target=follow, args=(condition, api, job_id), daemon=True)
                   for condition, (api, job_id) in jobs.items()]
        for thread in threads:
            thread.start()
        for thread in threads:
            thread.join()
    return finals


def _report_round(number: int, participants: dict[str, GatewayApi], finals: dict[str, Any],
                  console: Console) -> None:
    for condition, api in participants.items():
        final = finals.get(condition, {})
        if final.get("state") != "succeeded":
            console.print(f"[red]{LABELS[condition]}: train-and-test failed: "
                          f"{final.get('error')}[/red]")
            continue
        history = api.get("/history")
        eas = history[-1]["nominal_eas"] if history else None
        timings = ", ".join(f"{name} {seconds:.1f}s"
                            for name, seconds in final.get("stage_timings", {}).items())
        title = f"{LABELS[condition]} — round {number}: EAS {_fmt(eas)}  ({timings})"
        if condition == "interpret":
            console.print(Panel(api.get("/strategy")["summary"], title=title, expand=False))
        else:
            console.print(title)


def _fmt(value: Any) -> str:
    return "—" if value is None else f"{float(value):.1f}"


def _test_and_submit(participants: dict[str, GatewayApi], options: DemoOptions,
                     console: Console) -> None:
    for condition, api in participants.items():
        scores = []
        for start in TEST_STARTS:
            drive = api.post("/rollouts", {"start": start.to_dict(),
                                           "max_steps": options.test_max_steps})
            scores.append(drive["eas"])
        api.post("/submit", {})
        console.print(f"{LABELS[condition]}: tested from {len(scores)} starts "
                      f"(EAS {', '.join(_fmt(s) for s in scores)}), submitted")


def _evaluate(experimenter: GatewayApi, participants: dict[str, GatewayApi], profile: str,
              console: Console) -> dict[str, dict[str, Any]]:
    jobs = {}
    for condition, api in participants.items():
        me = api.get("/me")
        jobs[condition] = (me, experimenter.post(
            f"/admin/participants/{me['participant_id']}/evaluations", {"profile": profile}))
    summaries: dict[str, dict[str, Any]] = {}
    with _progress(console) as progress:
        tasks = {c: progress.add_task(LABELS[c], total=1.0, status="queued") for c in jobs}
        while len(summaries) < len(jobs):
            for condition, (me, job) in jobs.items():
                if condition in summaries:
                    continue
                row = experimenter.get(f"/admin/jobs/{job['id']}")
                progress.update(tasks[condition], completed=row["progress"],
                                status=row["message"] or row["state"])
                if row["state"] == "failed":
                    raise ApiFailure(500, "evaluation_failed", str(row["error"]))
                if row["state"] == "succeeded":
                    progress.update(tasks[condition], completed=1.0, status="succeeded")
                    policy_id = (row["result"] or {}).get("policy_id", me["submitted_policy_id"])
                    evaluations = experimenter.get(f"/admin/policies/{policy_id}/evaluations")
                    summaries[condition] = evaluations[-1]["summary"]
            time.sleep(0.5)
    return summaries


def _comparison(summaries: dict[str, dict[str, Any]], profile: str) -> Table:
    table = Table(title=f"Mean EAS on the evaluation suite ({profile} profile)")
    table.add_column("condition")
    for column in SUITE_COLUMNS:
        table.add_column(column, justify="right")
    table.add_column("all runs", justify="right")
    for condition, summary in summaries.items():
        cells, total, count = [], 0.0, 0
        for column in SUITE_COLUMNS:
            row = summary.get(column)
            cells.append(_fmt(row["mean_eas"]) if row else "—")
            if row:
                total += row["mean_eas"] * row["n"]
                count += row["n"]
        table.add_row(LABELS[condition], *cells, _fmt(total / count if count else None))
    return table


def run_demo(options: DemoOptions, console: Console | None = None) -> int:
    """Run the whole demo; 0 when every round trained and both agents were evaluated."""
    console = console or Console()
    try:
        return _run(options, console)
    except ApiFailure as failure:
        hint = " (is --key the system's experimenter key?)" if failure.status == 401 else ""
        console.print(f"[red]the gateway refused a request: {failure}{hint}[/red]")
        return 1


def _run(options: DemoOptions, console: Console) -> int:
    with running_system(options, console) as url:
        experimenter = GatewayApi(url, options.experimenter_key)
        # unique per run: two demos against one system in the same second must not collide
        name = f"demo-{time.strftime('%Y%m%d-%H%M%S')}-{uuid.uuid4().hex[:6]}"
        study = experimenter.post("/studies", {"name": name,
                                               "description": "interpret demo", "min_tests": 4})
        participants = {c: _enrol(experimenter, url, study["id"], c) for c in CONDITIONS}
        track_seed = 0
        for number, round_ in enumerate(ROUNDS[:options.rounds], start=1):
            console.rule(f"Round {number}")
            _instruct(participants["interpret"], round_.instructions, round_.set_aside)
            for text in round_.instructions:
                console.print(f"  teacher says: [italic]{text}[/italic]")
            for demo in round_.demos:
                npz = _drive(demo, track_seed)
                for api in participants.values():
                    api.post("/demonstrations", content=npz)
                console.print(f"  teacher '{demo.teacher}' drove a demonstration from "
                              f"{demo.start.to_dict()}")
            jobs = {c: (api, api.post("/train-and-test")["id"])
                    for c, api in participants.items()}
            finals = _follow_jobs(jobs, console)
            _report_round(number, participants, finals, console)
            if any(final.get("state") != "succeeded" for final in finals.values()):
                return 1
        console.rule("Testing, submitting and evaluating")
        _test_and_submit(participants, options, console)
        summaries = _evaluate(experimenter, participants, options.profile, console)
        console.print(_comparison(summaries, options.profile))
    return 0
