"""`interpret bench load`: a lab's load on the system, measured — N participants reading their
pages as the web UI does and pressing train-and-test at a pace, for a fixed time.

Phases, in one run (so every figure has its baseline beside it):

1. **idle**: every participant reads pages (`load_lab`: the home page's reads and thumbnails,
   the strategy page, a test drive's replay) with think times, while no job runs: the reads'
   and `/health`'s baseline on this machine at this moment.
2. **warm-up**, then **calibration**: two train-and-tests per train worker at once (each
   worker's first job starts its sandbox's fork server, a one-off cost reported apart), then a
   few one at a time, nobody reading: what one costs in CPU-seconds (the workers and their
   sandboxed children, from /proc) and in wall time alone.
3. **one phase per pace** (`study`: a train-and-test every 2-4 minutes each, as people teach
   between tries; `stress`: every 30-60 s): reads and train-and-tests together for `duration_s`,
   then the jobs still running are followed to their end (no new presses, no reads). Reads
   p50/p95/p99, queued -> started and queued -> finished p50/p95, jobs per minute, the CPU each
   part of the system used, and from the measured cost the cores a lab of N needs at that pace
   for a given job-start p95 (`load_model`).

At the end every job is checked to have ended once, with exactly one history entry if it
succeeded and none if it failed. `/health` is asked every half second throughout: its
latency per phase is the machine's own baseline (no auth, no store). The load average and the
CPU the rest of the machine used are reported per phase: on a shared machine they say how far
a figure can be trusted.

With no gateway at `--url` it starts a whole local system through the launcher
(`workers_per_queue` workers per queue) and stops it at the end; only then can it measure the
system's CPU (its processes are the bench's children). Loopback addresses only.
"""

from __future__ import annotations

import asyncio
import os
import random
import statistics
import time
import uuid
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any
from urllib.parse import urlsplit

import httpx

from interpretrt.bench import load_lab as lab
from interpretrt.bench.load_cpu import CpuSample, SystemCpu
from interpretrt.bench.load_model import lab_estimate, percentile

LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")
#: The goals of issue #16 at the study's pace: reads p95 and job start p95.
READ_GOAL_MS = 100.0
WAIT_GOAL_S = 30.0
PACES = {pace.name: pace for pace in (lab.STUDY_PACE, lab.STRESS_PACE)}
HEALTH_EVERY_S = 0.5


@dataclass
class LoadOptions:
    url: str = "http://127.0.0.1:8000"
    experimenter_key: str = "dev-experimenter-key"
    participants: int = 34
    #: Seconds a participant spends on a page before opening the next one (drawn uniformly).
    think_s: tuple[float, float] = (0.5, 1.0)
    idle_s: float = 30.0
    calibration_jobs: int = 3
    paces: tuple[str, ...] = ("study", "stress")
    #: Seconds of load per pace; the jobs still running then are followed to their end.
    duration_s: float = 180.0
    drain_s: float = 300.0
    wait_goal_s: float = WAIT_GOAL_S
    read_goal_ms: float = READ_GOAL_MS
    #: For a system started here: workers per queue, and training cut short (None: the
    #: paper's 800 batches, as a lab runs it).
    workers_per_queue: int = 2
    train_batches: int | None = None
    start_system: bool = True
    seed: int = 0
    #: A nice value: run the first pace once more, first, with the workers (and their
    #: sandboxed children) at that CPU priority, then put them back: an A/B of the workers'
    #: priority in one run. None: no such phase.
    compare_nice: int | None = None


@dataclass
class Phase:
    name: str
    began: float
    window_end: float | None = None
    ended: float | None = None
    load_start: tuple[float, float, float] = (0.0, 0.0, 0.0)
    load_end: tuple[float, float, float] = (0.0, 0.0, 0.0)
    cpu_window: CpuSample | None = None
    cpu_all: CpuSample | None = None
    pace: lab.Pace | None = None


@dataclass
class LoadRun:
    recorder: lab.Recorder = field(default_factory=lab.Recorder)
    phases: list[Phase] = field(default_factory=list)
    people: list[lab.LabParticipant] = field(default_factory=list)
    calibration: list[dict[str, Any]] = field(default_factory=list)
    #: job id -> its row and its children's, fetched after the load.
    details: dict[str, dict[str, Any]] = field(default_factory=dict)
    exactly_once: dict[str, Any] = field(default_factory=dict)
    cpu_measured: bool = False
    #: Where progress lines go (phase starts).
    say: Callable[[str], None] = field(default=lambda line: None, repr=False)


def check_loopback(url: str) -> None:
    host = urlsplit(url).hostname or ""
    if host not in LOOPBACK_HOSTS:
        raise SystemExit(f"the load bench only talks to loopback addresses; {url!r} points at "
                         f"{host!r}: use http://127.0.0.1:<port>")


def parse_range(text: str, what: str) -> tuple[float, float]:
    """'0.5-1' -> (0.5, 1.0); one number is a fixed value."""
    parts = text.split("-")
    try:
        low, high = (float(parts[0]), float(parts[-1])) if len(parts) <= 2 else (None, None)
    except ValueError:
        low = high = None
    if low is None or high is None or low < 0 or high < low:
        raise ValueError(f"{what} must be seconds as 'LOW-HIGH' (e.g. 0.5-1) or one number, "
                         f"not {text!r}")
    return low, high


# --- setting up the lab --------------------------------------------------------------------
_DEMOS: list[bytes] = []


def _demonstrations() -> list[bytes]:
    """Two real drives on the study's track (expert and slow teacher), made once per process:
    a policy cloned from them drives the whole test lap, as a lab's does."""
    if not _DEMOS:
        from interpretrt.carracing.teachers import drive_demonstration

        _DEMOS.extend(drive_demonstration(teacher, 0, seed=seed, max_steps=600).to_npz()
                      for teacher, seed in (("expert", 0), ("slow", 1)))
    return _DEMOS


async def _enrol(api: httpx.AsyncClient, url: str, study_id: int, index: int,
                 seed: int) -> lab.LabParticipant:
    condition = "interpret" if index % 2 == 0 else "baseline"
    enrolled = await api.post(f"/studies/{study_id}/participants",
                              json={"label": f"load-{index}", "condition": condition})
    enrolled.raise_for_status()
    joined = await api.post("/join", json={"join_code": enrolled.json()["join_code"]})
    joined.raise_for_status()
    body = joined.json()
    client = httpx.AsyncClient(base_url=url + "/api/v1", timeout=120.0,
                               headers={"Authorization": f"Bearer {body['token']}"})
    person = lab.LabParticipant(index, body["participant_id"], condition, client,
                                random.Random(seed * 1000 + index))
    if person.interpret:
        for text in lab.INSTRUCTIONS[:2]:
            (await client.post("/instructions", json={"text": text})).raise_for_status()
        person.instructions_given = 2
    for npz in _demonstrations():
        (await client.post("/demonstrations", content=npz)).raise_for_status()
    return person


# --- phases --------------------------------------------------------------------------------
def _begin(run: LoadRun, name: str) -> Phase:
    phase = Phase(name, time.monotonic(), load_start=os.getloadavg())
    run.phases.append(phase)
    run.recorder.phase = name
    run.say(f"phase {name} (load average {phase.load_start[0]:.1f}, "
            f"{len(run.recorder.jobs)} jobs so far)")
    return phase


async def _health(rec: lab.Recorder, url: str, stop: asyncio.Event) -> None:
    async with httpx.AsyncClient(base_url=url, timeout=30.0) as client:
        while not stop.is_set():
            await rec.get(client, "/health", "/health")
            await asyncio.sleep(HEALTH_EVERY_S)


async def _idle(run: LoadRun, options: LoadOptions, cpu: SystemCpu) -> None:
    phase = _begin(run, "idle")
    before = cpu.sample()
    until = time.monotonic() + options.idle_s
    await asyncio.gather(*(lab.read_pages(p, run.recorder, options.think_s, until)
                           for p in run.people))
    phase.window_end = phase.ended = time.monotonic()
    phase.cpu_window = phase.cpu_all = cpu.sample().minus(before)
    phase.load_end = os.getloadavg()


async def _warm_up(run: LoadRun, options: LoadOptions, cpu: SystemCpu) -> None:
    """Train-and-tests at once, two per train worker, so each worker has started its sandbox's
    fork server (torch imported, warmed) before a job's cost is measured: the first job of a
    worker pays for that once, several times a warm job's CPU."""
    phase = _begin(run, "warm-up")
    before = cpu.sample()
    until = time.monotonic() + options.drain_s
    people = run.people[:2 * options.workers_per_queue]
    await asyncio.gather(*(lab.train_and_test(p, run.recorder, "warm-up", until)
                           for p in people))
    phase.window_end = phase.ended = time.monotonic()
    phase.cpu_window = phase.cpu_all = cpu.sample().minus(before)
    phase.load_end = os.getloadavg()


async def _calibrate(run: LoadRun, options: LoadOptions, cpu: SystemCpu) -> None:
    """Train-and-tests one at a time on a quiet system: CPU-seconds and wall time of one."""
    phase = _begin(run, "calibration")
    before = cpu.sample()
    for number in range(options.calibration_jobs):
        person = run.people[number % len(run.people)]
        start = cpu.sample()
        record = await lab.train_and_test(person, run.recorder, "calibration",
                                          time.monotonic() + options.drain_s)
        await asyncio.sleep(0.5)  # the worker's last store calls after the end event
        spent = cpu.sample().minus(start)
        if record is None or record.row is None:
            continue
        run.calibration.append({"job_id": record.job_id, "condition": person.condition,
                                "cpu_s": round(spent.of("worker:"), 2),
                                "system_cpu_s": round(spent.system_s, 2),
                                "wall_s": round((record.ended or 0) - record.pressed, 2),
                                "state": record.row.get("state"),
                                "stage_timings": record.row.get("stage_timings", {})})
    phase.window_end = phase.ended = time.monotonic()
    phase.cpu_window = phase.cpu_all = cpu.sample().minus(before)
    phase.load_end = os.getloadavg()


async def _paced(run: LoadRun, options: LoadOptions, pace: lab.Pace, cpu: SystemCpu,
                 label: str | None = None) -> None:
    phase = _begin(run, label or pace.name)
    phase.pace = pace
    before = cpu.sample()
    until = time.monotonic() + options.duration_s
    drain_until = until + options.drain_s
    readers = [asyncio.create_task(lab.read_pages(p, run.recorder, options.think_s, until))
               for p in run.people]
    pressers = [asyncio.create_task(lab.press_at_pace(p, run.recorder, pace, until,
                                                      drain_until, phase.name))
                for p in run.people]
    await asyncio.gather(*readers)
    phase.window_end = time.monotonic()
    phase.cpu_window = cpu.sample().minus(before)
    phase.load_end = os.getloadavg()
    await asyncio.gather(*pressers)
    phase.ended = time.monotonic()
    phase.cpu_all = cpu.sample().minus(before)


# --- after the load ------------------------------------------------------------------------
def _parse(value: str | None) -> datetime | None:
    return datetime.fromisoformat(value) if value else None


async def _details(run: LoadRun) -> None:
    """Every job's final row and its first stage's start (not part of the measured reads)."""
    from interpretrt.jobs.chain import child_id

    by_id = {p.participant_id: p for p in run.people}
    for record in run.recorder.jobs:
        client = by_id[record.participant].client
        row = (await client.get(f"/jobs/{record.job_id}")).json()
        starts: list[datetime] = []
        for step in ("restructure", "train"):
            child = await client.get(f"/jobs/{child_id(record.job_id, step)}")
            if child.status_code == 200 and child.json().get("started_at"):
                starts.append(datetime.fromisoformat(child.json()["started_at"]))
        created, finished = _parse(row.get("created_at")), _parse(row.get("finished_at"))
        started = min(starts) if starts else None
        run.details[record.job_id] = {
            "state": row.get("state"), "stage_timings": row.get("stage_timings") or {},
            "queued_to_started_s": (started - created).total_seconds()
            if started and created else None,
            "queued_to_finished_s": (finished - created).total_seconds()
            if finished and created else None,
            "restructured": "restructure" in (row.get("stage_timings") or {})}


async def _check_exactly_once(run: LoadRun) -> None:
    """Each job ended once: terminal, one history entry if it succeeded, none if it failed,
    and no history entry without a job of the bench."""
    from interpretrt.jobs.chain import child_id

    problems: list[str] = []
    jobs_of: dict[int, set[str]] = {}
    for record in run.recorder.jobs:
        jobs_of.setdefault(record.participant, set()).add(record.job_id)
    for person in run.people:
        history = (await person.client.get("/history")).json()
        counts: dict[str | None, int] = {}
        for entry in history:
            # the entry is written by the chain's test step, under that child's id
            job_id = entry.get("job_id") or ""
            parent = job_id.removesuffix(child_id("", "test"))
            counts[parent] = counts.get(parent, 0) + 1
        for job_id in sorted(jobs_of.get(person.participant_id, set())):
            state = run.details.get(job_id, {}).get("state")
            expected = 1 if state == "succeeded" else 0
            if state not in ("succeeded", "failed"):
                problems.append(f"job {job_id} did not end (state {state})")
            elif counts.get(job_id, 0) != expected:
                problems.append(f"job {job_id} ({state}) has {counts.get(job_id, 0)} history "
                                f"entries, not {expected}")
        for job_id, count in counts.items():
            if job_id not in jobs_of.get(person.participant_id, set()):
                problems.append(f"participant {person.participant_id}: {count} history "
                                f"entries of job {job_id}, which the bench did not start")
    pressed = [record.job_id for record in run.recorder.jobs]
    if len(set(pressed)) != len(pressed):
        problems.append(f"{len(pressed) - len(set(pressed))} presses got a job already running")
    run.exactly_once = {"jobs": len(set(pressed)), "ok": not problems, "problems": problems}


async def run_load(url: str, options: LoadOptions,
                   say: Callable[[str], None] | None = None) -> LoadRun:
    run = LoadRun()
    if say is not None:
        run.say = say
    cpu = SystemCpu()
    run.cpu_measured = bool(cpu.worker_pids())
    headers = {"Authorization": f"Bearer {options.experimenter_key}"}
    limits = httpx.Limits(max_connections=400, max_keepalive_connections=400)
    stop_health = asyncio.Event()
    async with httpx.AsyncClient(base_url=url + "/api/v1", headers=headers, timeout=60.0,
                                 limits=limits) as api:
        # unique per run: two runs within one second must not collide on the study's name
        name = f"load-{time.strftime('%Y%m%d-%H%M%S')}-{uuid.uuid4().hex[:6]}"
        created = await api.post("/studies", json={"name": name})
        if created.status_code != 201:
            raise RuntimeError(f"the gateway refused to create the bench's study "
                               f"({created.status_code}): {created.text[:300]}")
        study_id = created.json()["id"]
        await asyncio.to_thread(_demonstrations)
        enrol = asyncio.Semaphore(4)

        async def one(index: int) -> lab.LabParticipant:
            async with enrol:
                return await _enrol(api, url, study_id, index, options.seed)

        run.people = list(await asyncio.gather(*(one(i) for i in range(options.participants))))
        health = asyncio.create_task(_health(run.recorder, url, stop_health))
        try:
            await _idle(run, options, cpu)
            if options.calibration_jobs:
                await _warm_up(run, options, cpu)
                await _calibrate(run, options, cpu)
            if options.compare_nice is not None and run.cpu_measured and options.paces:
                launched = cpu.sample().nice.get("worker:train", 0)
                cpu.renice(options.compare_nice)
                await _paced(run, options, PACES[options.paces[0]], cpu,
                             f"{options.paces[0]}, workers nice {options.compare_nice}")
                cpu.renice(launched)  # back (lowering it again needs root or CAP_SYS_NICE)
            for name in options.paces:
                await _paced(run, options, PACES[name], cpu)
            stop_health.set()
            await health
            run.recorder.recording = False
            await _details(run)
            await _check_exactly_once(run)
        finally:
            stop_health.set()
            await asyncio.gather(health, return_exceptions=True)
            await asyncio.gather(*(person.client.aclose() for person in run.people))
    return run


# --- figures -------------------------------------------------------------------------------
def _spread(values: Sequence[float], digits: int = 1) -> dict[str, Any]:
    def r(q: float) -> float | None:
        value = percentile(values, q)
        return None if value is None else round(value, digits)
    return {"n": len(values), "p50": r(50), "p95": r(95), "p99": r(99),
            "max": round(max(values), digits) if values else None}


def _reads(rec: lab.Recorder, phase: str) -> dict[str, Any]:
    routes = {route: values for (name, route), values in rec.reads.items()
              if name == phase and route != "/health"}
    everything = [v for values in routes.values() for v in values]
    return {"all_ms": _spread(everything), "resent_reads": rec.retries.get(phase, 0),
            # recordings the browser cache answered without a request, and 304s (in all_ms)
            "cache_hits": rec.cache_hits.get(phase, 0),
            "not_modified": rec.not_modified.get(phase, 0),
            "routes_ms": {route: _spread(values) for route, values in sorted(routes.items())},
            "pages_ms": {page: _spread(values) for (name, page), values
                         in sorted(rec.pages.items()) if name == phase},
            "health_ms": _spread(rec.reads.get((phase, "/health"), []))}


READ_SIDE = ("gateway", "store", "simulator", "redis")


def _read_demand(rec: lab.Recorder, phase: Phase, options: LoadOptions) -> dict[str, Any] | None:
    """CPU per read, and the cores the reads would take if no page waited: the participants'
    page rate at the think time alone, times the reads per page, times the CPU per read. (What
    the read side got is less when it was starved: the pages then took longer, so came less
    often.)"""
    sample = phase.cpu_window
    reads = sum(len(v) for (name, route), v in rec.reads.items()
                if name == phase.name and route != "/health")
    pages = sum(len(v) for (name, page), v in rec.pages.items()
                if name == phase.name and page != "after a job")
    if sample is None or not reads or not pages:
        return None
    cpu_per_read = sum(sample.of(role) for role in READ_SIDE) / reads
    pages_per_s = options.participants / (sum(options.think_s) / 2.0)
    return {"cpu_ms_per_read": round(cpu_per_read * 1000.0, 2),
            "reads_per_page": round(reads / pages, 2),
            "cores_if_pages_took_no_time": round(pages_per_s * reads / pages * cpu_per_read, 2)}


def _cpu(sample: CpuSample | None, seconds: float, measured: bool) -> dict[str, Any] | None:
    if sample is None or seconds <= 0:
        return None
    ours = sample.system_s + sample.bench_s
    result: dict[str, Any] = {
        "seconds": round(seconds, 1),
        "machine_busy_cores": round(sample.machine_busy_s / seconds, 2),
        "bench_clients_cores": round(sample.bench_s / seconds, 2)}
    if measured:
        result.update({
            "roles_cpu_s": {role: round(value, 1) for role, value in sorted(sample.roles.items())},
            "workers_cores": round(sample.of("worker:") / seconds, 2),
            "reads_side_cores": round(sum(sample.of(r) for r in READ_SIDE) / seconds, 2),
            "others_cores": round(max(0.0, sample.machine_busy_s - ours) / seconds, 2),
            "nice": dict(sorted(sample.nice.items()))})
    return result


def _job_figures(run: LoadRun, phase: Phase) -> dict[str, Any]:
    records = [r for r in run.recorder.jobs if r.phase == phase.name]
    details = [run.details.get(r.job_id, {}) for r in records]
    starts = [d["queued_to_started_s"] for d in details if d.get("queued_to_started_s") is not None]
    finishes = [d["queued_to_finished_s"] for d in details
                if d.get("queued_to_finished_s") is not None]
    window = (phase.window_end or phase.began) - phase.began
    in_window = [r for r in records if r.ended is not None and phase.window_end is not None
                 and r.ended <= phase.window_end and r.row is not None]
    stages: dict[str, list[float]] = {}
    for d in details:
        for stage, seconds in d.get("stage_timings", {}).items():
            stages.setdefault(stage, []).append(seconds)
    return {
        "pressed": len(records),
        "succeeded": sum(d.get("state") == "succeeded" for d in details),
        "failed": sum(d.get("state") == "failed" for d in details),
        "restructured": sum(bool(d.get("restructured")) for d in details),
        "queued_to_started_s": _spread(starts), "queued_to_finished_s": _spread(finishes),
        "finished_in_window_per_min": round(len(in_window) / window * 60.0, 2) if window else None,
        "stage_s": {stage: _spread(values) for stage, values in sorted(stages.items())},
        "sse_reopened": sum(max(0, r.streams - 1) for r in records)}


def report_dict(run: LoadRun, options: LoadOptions) -> dict[str, Any]:
    """The figures as one JSON-able object (what `--json` prints)."""
    rec = run.recorder
    calibrated = [c for c in run.calibration if c["state"] == "succeeded"]
    job_cpu = statistics.median(c["cpu_s"] for c in calibrated) if calibrated else None
    job_wall = statistics.median(c["wall_s"] for c in calibrated) if calibrated else None
    result: dict[str, Any] = {
        "participants": options.participants, "think_s": list(options.think_s),
        "duration_s": options.duration_s, "cores_here": os.cpu_count(),
        "cpu_measured": run.cpu_measured,
        "goals": {"reads_p95_ms": options.read_goal_ms, "start_p95_s": options.wait_goal_s},
        "phases": {}, "calibration": {"jobs": run.calibration, "job_cpu_s": job_cpu,
                                      "job_wall_s": job_wall},
        "exactly_once": run.exactly_once, "failures": rec.failures[:50],
        "failure_count": len(rec.failures)}
    for phase in run.phases:
        window = (phase.window_end or phase.began) - phase.began
        figures: dict[str, Any] = {
            "seconds": round(window, 1),
            "drain_s": round((phase.ended or phase.began) - (phase.window_end or phase.began), 1),
            "loadavg_start": [round(v, 2) for v in phase.load_start],
            "loadavg_end": [round(v, 2) for v in phase.load_end],
            **_reads(rec, phase.name),
            "cpu": _cpu(phase.cpu_window, window, run.cpu_measured),
            "read_demand": _read_demand(rec, phase, options) if run.cpu_measured else None}
        if phase.pace is not None:
            pace = phase.pace
            jobs = _job_figures(run, phase)
            figures["interval_s"] = list(pace.interval_s)
            figures["jobs"] = jobs
            total = (phase.ended or phase.began) - phase.began
            if run.cpu_measured and phase.cpu_all is not None and jobs["pressed"]:
                figures["worker_cpu_per_job_s"] = round(
                    phase.cpu_all.of("worker:") / max(1, jobs["succeeded"] + jobs["failed"]), 2)
                figures["cpu_including_drain"] = _cpu(phase.cpu_all, total, True)
            reads_p95 = figures["all_ms"]["p95"]
            start_p95 = jobs["queued_to_started_s"]["p95"]
            figures["goal"] = {
                "reads_p95_met": None if reads_p95 is None else reads_p95 < options.read_goal_ms,
                "start_p95_met": None if start_p95 is None else start_p95 < options.wait_goal_s}
            if job_cpu is not None and job_wall is not None:
                # the reads' demand, not what a starved read side got
                read_cores = (figures["read_demand"] or {}).get(
                    "cores_if_pages_took_no_time", (figures["cpu"] or {}).get(
                        "reads_side_cores", 0.0))
                figures["lab_needs"] = {
                    f"wait_{int(wait)}s": lab_estimate(options.participants, pace.interval_s,
                                                       job_cpu, job_wall, wait, read_cores)
                    for wait in sorted({options.wait_goal_s, 10.0, 60.0})}
        if phase.name == "warm-up" and run.cpu_measured and phase.cpu_all is not None:
            warm_up = [r for r in rec.jobs if r.phase == "warm-up" and r.row is not None]
            figures["worker_cpu_per_job_s"] = round(
                phase.cpu_all.of("worker:") / max(1, len(warm_up)), 2)
        result["phases"][phase.name] = figures
    return result


#: Others using more than this share of the machine make a phase's figures unjudgeable.
SHARED_WARNING = 0.25


def _fmt(*values: Any) -> str:
    return " / ".join("-" if v is None else f"{v:g}" for v in values)


def report_lines(figures: dict[str, Any]) -> list[str]:
    """The report for people: a few lines per phase, then the verdicts (what the CLI prints)."""
    low, high = figures["think_s"]
    lines = [f"{figures['participants']} participants, a page every {low:g}-{high:g} s; "
             f"{figures['cores_here']} cores here"]
    for name, phase in figures["phases"].items():
        reads, health, cpu = phase["all_ms"], phase["health_ms"], phase.get("cpu") or {}
        lines.append(f"{name} ({phase['seconds']:g} s"
                     + (f" + {phase['drain_s']:g} s drain" if phase["drain_s"] else "")
                     + f", load average {phase['loadavg_start'][0]:.1f} -> "
                       f"{phase['loadavg_end'][0]:.1f})")
        lines.append(f"  reads p50/p95/p99 {_fmt(reads['p50'], reads['p95'], reads['p99'])} ms "
                     f"({reads['n']}); /health p50/p95 {_fmt(health['p50'], health['p95'])} ms")
        if phase.get("cache_hits") or phase.get("not_modified"):
            lines.append(f"  recordings from the browser cache: {phase['cache_hits']} without a "
                         f"request, {phase['not_modified']} after a 304")
        jobs = phase.get("jobs")
        if jobs:
            lines.append(
                f"  jobs {jobs['pressed']} ({jobs['failed']} failed): queued -> started p50/p95 "
                f"{_fmt(jobs['queued_to_started_s']['p50'], jobs['queued_to_started_s']['p95'])} "
                f"s, -> finished {_fmt(jobs['queued_to_finished_s']['p50'], jobs['queued_to_finished_s']['p95'])} s, "  # noqa: E501
                f"{_fmt(jobs['finished_in_window_per_min'])} finished/min")
        if "workers_cores" in cpu:
            lines.append(f"  cores: workers {cpu['workers_cores']:g}, read side "
                         f"{cpu['reads_side_cores']:g}, bench {cpu['bench_clients_cores']:g}, "
                         f"other work on the machine {cpu['others_cores']:g}")
            if cpu["others_cores"] > SHARED_WARNING * (figures["cores_here"] or 1):
                lines.append("  (the machine was shared: read this phase beside its baseline)")
        demand = phase.get("read_demand")
        if demand:
            lines.append(f"  reads: {demand['cpu_ms_per_read']:g} ms CPU each, "
                         f"{demand['reads_per_page']:g} per page; "
                         f"{demand['cores_if_pages_took_no_time']:g} cores if no page waited")
        if "worker_cpu_per_job_s" in phase:
            lines.append(f"  worker CPU per job {phase['worker_cpu_per_job_s']:g} s")
    calibration = figures["calibration"]
    if calibration["job_cpu_s"] is not None:
        lines.append(f"one train-and-test alone: {calibration['job_cpu_s']:g} CPU-s in the "
                     f"workers, {calibration['job_wall_s']:g} s from press to end (median of "
                     f"{len(calibration['jobs'])})")
    verdict = {True: "met", False: "missed", None: "not measured"}
    for name, phase in figures["phases"].items():
        if "goal" not in phase:
            continue
        goal = phase["goal"]
        lines.append(f"{name}: reads p95 < {figures['goals']['reads_p95_ms']:g} ms "
                     f"{verdict[goal['reads_p95_met']]}, job start p95 < "
                     f"{figures['goals']['start_p95_s']:g} s {verdict[goal['start_p95_met']]}")
        for need in (phase.get("lab_needs") or {}).values():
            lines.append(f"  start p95 <= {need['wait_p95_s']:g} s: {need['cores']} cores "
                         f"({need['cores_for_jobs']} for {need['jobs_per_min']:g} jobs/min of "
                         f"{need['job_cpu_s']:g} CPU-s, {need['cores_for_reads']:g} for the "
                         f"reads), {need['train_workers']} train workers")
    once = figures["exactly_once"]
    lines.append(f"every job ended exactly once: {'yes' if once.get('ok') else 'NO'} "
                 f"({once.get('jobs', 0)} jobs)")
    lines += once.get("problems", [])[:10]
    lines += [f"failure: {failure}" for failure in figures["failures"][:10]]
    if figures["failure_count"] > 10:
        lines.append(f"... {figures['failure_count'] - 10} more failures (--json lists 50)")
    return lines


def print_report(figures: dict[str, Any]) -> None:
    for line in report_lines(figures):
        print(line)


def run_bench(options: LoadOptions, as_json: bool = False) -> int:
    """Run the bench against `options.url`, or against a local system it starts and stops.

    With `as_json` the only thing on stdout is one JSON object; progress goes to stderr."""
    import json
    import sys

    from interpretrt.study_simulation.system import gateway_answers, given_system, started_system

    check_loopback(options.url)

    def say(line: str) -> None:
        print(line, file=sys.stderr if as_json else sys.stdout, flush=True)

    if gateway_answers(options.url):
        system = given_system(options.url)
    elif not options.start_system:
        raise SystemExit(f"no gateway answers at {options.url}: start one with `interpret up` "
                         "or leave out --no-start")
    else:
        env = {} if options.train_batches is None else {
            "INTERPRET_JOBS_TRAIN_BATCHES": str(options.train_batches)}
        system = started_system(options.workers_per_queue, say, env)
    with system as url:
        check_loopback(url)
        run = asyncio.run(run_load(url, options, say))
    figures = report_dict(run, options)
    if as_json:
        print(json.dumps(figures))
    else:
        print_report(figures)
    return 1 if run.recorder.failures or not run.exactly_once.get("ok") else 0
