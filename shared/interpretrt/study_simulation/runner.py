"""`run_simulation(options)`: a whole simulated study, from an empty system to the analysis.

1. the system: a running one (`gateway_url`), or a local one started through the launcher;
2. the study, with the paper's protocol (or the quick one), and its enrolment;
3. every participant at once (asyncio), each arriving a little after the previous, as in a lab;
4. the experimenter waits for every evaluation, downloads `analysis.zip` and a snapshot of the
   store's view, and runs the analysis on the export (`interpretrt.analysis`).

Demonstrations recorded locally run in a small process pool: Box2D and numpy in the event loop's
process would stall every participant's drive socket while one records.
"""

from __future__ import annotations

import asyncio
import json
import multiprocessing
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import AbstractContextManager, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from interpretrt.study_simulation import study
from interpretrt.study_simulation.client import ApiClient, StepFailed
from interpretrt.study_simulation.driver import DrivingSkill, record_npz
from interpretrt.study_simulation.participant import run_participant
from interpretrt.study_simulation.profiles import Profile, make_profiles
from interpretrt.study_simulation.progress import PHASES, StudyProgress
from interpretrt.study_simulation.session import Outcome, Recorder, Timeouts
from interpretrt.study_simulation.system import DEVELOPMENT_KEY, given_system, started_system

EXPORT_FILE = "analysis.zip"
STORE_FILE = "store.json"
ANALYSIS_DIR = "analysis"


@dataclass
class SimulationOptions:
    participants: int = 34
    quick: bool = False
    seed: int = 0
    workers_per_queue: int = 2
    #: A running system to use; None starts one here.
    gateway_url: str | None = None
    experimenter_key: str = DEVELOPMENT_KEY
    #: Extra participants who decline the consent form (withdrawn, not analysed).
    decliners: int = 0
    #: Where analysis.zip, store.json and the analysis (report.html, results.csv) go.
    out_dir: Path = Path("var/study-simulation")
    #: Seconds over which the participants arrive (the first at 0).
    arrival_spread_s: float = 10.0
    recorder_processes: int = 2
    #: Behaviour-cloning batches of the system started here (None: the paper's 800).
    train_batches: int | None = None
    #: Show the progress bars (off: only the phase lines).
    live_progress: bool = True
    timeouts: Timeouts = field(default_factory=Timeouts)


@dataclass
class StudyRun:
    """What the participants and the experimenter did, before the analysis."""

    study: dict[str, Any]
    outcomes: list[Outcome]
    export: Path | None
    snapshot: dict[str, Any] | None
    failures: list[str]
    timings: dict[str, float]
    #: The evaluation jobs' final rows (created, started, finished).
    evaluations: list[dict[str, Any]] = field(default_factory=list)


def _recorder(pool: ProcessPoolExecutor) -> Recorder:
    async def record(skill: DrivingSkill, track_seed: int, start: dict[str, Any], seed: int,
                     max_steps: int, stop_after: int | None) -> bytes:
        loop = asyncio.get_running_loop()
        return await loop.run_in_executor(pool, record_npz, skill, track_seed, start, seed,
                                          max_steps, stop_after)
    return record


@contextmanager
def _timed(timings: dict[str, float], name: str) -> Iterator[None]:
    began = time.perf_counter()
    try:
        yield
    finally:
        timings[name] = round(time.perf_counter() - began, 2)


async def _participants(base_url: str, profiles: list[Profile], codes: list[str],
                        options: SimulationOptions, progress: StudyProgress) -> list[Outcome]:
    context = multiprocessing.get_context("spawn")  # no fork of a process with threads
    with ProcessPoolExecutor(options.recorder_processes, mp_context=context) as pool:
        recorder = _recorder(pool)
        gap = options.arrival_spread_s / max(1, len(profiles) - 1)

        async def one(index: int, profile: Profile, code: str) -> Outcome:
            await asyncio.sleep(index * gap)
            outcome = await run_participant(
                profile, code, base_url, recorder, options.timeouts,
                lambda phase: progress.done(phase, profile.label))
            if outcome.error:
                progress.failure(outcome.error)
            return outcome

        return list(await asyncio.gather(*(one(i, p, c) for i, (p, c) in
                                           enumerate(zip(profiles, codes, strict=True)))))


async def _run_study(base_url: str, options: SimulationOptions, progress: StudyProgress,
                     profiles: list[Profile], timings: dict[str, float]) -> StudyRun:
    api = ApiClient(base_url, "experimenter", options.experimenter_key,
                    options.timeouts.request_s)
    try:
        with _timed(timings, "study_setup_s"):
            created = await study.create_study(api, options.participants, options.quick,
                                               options.seed)
            codes = await study.enrol(api, int(created["id"]), profiles)
            enrolled = await api.get("reading the study", f"/studies/{created['id']}")
        extra = f", plus {options.decliners} who will decline" if options.decliners else ""
        progress.say(f"study {created['id']} ({created['name']}): enrolled "
                     f"{enrolled['participants_per_condition']} by the server's assignment"
                     f"{extra}")
        with _timed(timings, "participants_s"), progress:
            outcomes = await _participants(base_url, profiles, codes, options, progress)
        failures = [o.error for o in outcomes if o.error]
        with _timed(timings, "evaluations_s"):
            jobs = [o.evaluation_job_id for o in outcomes if o.evaluation_job_id]
            progress.say(f"waiting for {len(jobs)} evaluation(s) to finish")
            failed, evaluations = await study.wait_for_evaluations(
                api, jobs, options.timeouts.evaluations_s)
            failures += failed
        export, snapshot = await _export(api, int(created["id"]), options, progress, timings,
                                         failures)
        return StudyRun(study=enrolled, outcomes=outcomes, export=export, snapshot=snapshot,
                        failures=failures, timings=timings, evaluations=evaluations)
    finally:
        await api.aclose()


async def _export(api: ApiClient, study_id: int, options: SimulationOptions,
                  progress: StudyProgress, timings: dict[str, float],
                  failures: list[str]) -> tuple[Path | None, dict[str, Any] | None]:
    out = options.out_dir
    out.mkdir(parents=True, exist_ok=True)
    with _timed(timings, "export_s"):
        snapshot = await study.store_snapshot(api, study_id)
        (out / STORE_FILE).write_text(json.dumps(snapshot, indent=1), encoding="utf-8")
        try:
            data = await study.download_export(api, study_id)
        except StepFailed as failure:
            failures.append(str(failure))
            progress.failure(str(failure))
            return None, snapshot
        (out / EXPORT_FILE).write_bytes(data)
    progress.say(f"exported {len(data):,} bytes to {out / EXPORT_FILE}")
    return out / EXPORT_FILE, snapshot


def _system(options: SimulationOptions, say: Callable[[str], None]) -> AbstractContextManager[str]:
    if options.gateway_url:
        return given_system(options.gateway_url)
    env = {} if options.train_batches is None else {
        "INTERPRET_JOBS_TRAIN_BATCHES": str(options.train_batches)}
    return started_system(options.workers_per_queue, say, env)


def run_study(options: SimulationOptions, progress: StudyProgress) -> StudyRun:
    """Steps 1-4 without the analysis; the system started here is stopped before returning."""
    profiles = make_profiles(options.participants, options.seed, options.quick,
                             options.decliners)
    timings: dict[str, float] = {}
    began = time.perf_counter()
    with _system(options, lambda line: progress.say(f"  {line}")) as base_url:
        timings["system_start_s"] = round(time.perf_counter() - began, 2)
        run = asyncio.run(_run_study(base_url, options, progress, profiles, timings))
        stopping = time.perf_counter()
    timings["system_stop_s"] = round(time.perf_counter() - stopping, 2)
    return run


def phase_totals(options: SimulationOptions) -> dict[str, int]:
    """How many participants each progress bar counts up to."""
    totals = dict.fromkeys(PHASES, options.participants)
    totals["consent"] = options.participants + options.decliners
    return totals
