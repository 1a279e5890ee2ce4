"""`interpret bench load`: read latency and job throughput of the gateway with 34 participants.

Bounded and loopback only. It enrols N simulated participants (the paper's 34, half per
condition) in a fresh study, gives each a demonstration (and instructions in the InterPReT
condition), then:

1. reads: every participant reads its own state concurrently (`/me`, `/instructions`,
   `/demonstrations`, `/history`) for a fixed number of rounds; p50/p95 per endpoint. The
   baseline, measured in the same run at the same concurrency, is the gateway's `/health` (no auth,
   no store hop), so the ratio is what auth and the store cost per read. Participants start
   spread over one think time, as people do not all click at the same instant, and then keep
   their own pace (each read, then the think time), so reads do not arrive in lockstep.
2. jobs: one train-and-test while the workers are idle (its queue-to-start latency: the goal is
   under 1 s), then a wave of train-and-tests submitted at once (throughput, jobs per minute).
   While the wave trains, every participant keeps reading at the same pace: the latency of
   reads while the workers take the CPU (`reads_while_training`), as in a study where some
   participants wait for their agent while others look at theirs.

With no gateway at `--url` it starts a local system through the launcher with training cut short
(`INTERPRET_JOBS_TRAIN_BATCHES`), and stops it at the end. The bench's own clients share the
machine's cores with the system measured (every figure, the baseline included, pays for them);
`--json` prints the figures as one object (`report_dict`).
"""

from __future__ import annotations

import asyncio
import os
import statistics
import time
import uuid
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any
from urllib.parse import urlsplit

import httpx
import numpy as np

READ_PATHS = ("/me", "/instructions", "/demonstrations", "/history")
#: The key of the baseline's latencies, measured in the same run at the same concurrency.
BASELINE = "baseline /health"
#: The goal for the p95 of all reads, in milliseconds.
READ_GOAL_MS = 50.0
LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")


@dataclass
class LoadOptions:
    url: str = "http://127.0.0.1:8000"
    experimenter_key: str = "dev-experimenter-key"
    participants: int = 34
    read_rounds: int = 10
    #: Seconds each simulated participant waits between two reads (a person clicking, a page
    #: polling); 0 is a saturation test where latency is mostly queueing.
    think_s: float = 0.5
    wave: int = 4
    max_seconds: float = 300.0
    start_system: bool = True
    train_batches: int = 50


@dataclass
class Participant:
    id: int
    condition: str
    client: httpx.AsyncClient


@dataclass
class LoadReport:
    latencies_ms: dict[str, list[float]] = field(default_factory=dict)
    #: Reads (and the /health baseline) measured while the wave of train-and-tests ran.
    busy_latencies_ms: dict[str, list[float]] = field(default_factory=dict)
    idle_start_s: float | None = None
    wave_start_s: list[float] = field(default_factory=list)
    wave_seconds: float | None = None
    wave_jobs: int = 0
    failures: list[str] = field(default_factory=list)


def check_loopback(url: str) -> None:
    host = urlsplit(url).hostname or ""
    if host not in LOOPBACK_HOSTS:
        raise SystemExit(f"the load bench only talks to loopback addresses; {url!r} points at "
                         f"{host!r}: use http://127.0.0.1:<port>")


def percentile(values: Sequence[float], q: float) -> float:
    return float(np.percentile(np.asarray(values, dtype=np.float64), q))


def _demo_npz(seed: int) -> bytes:
    from interpretrt.carracing.start import NOMINAL_START
    from interpretrt.demonstration import Demonstration

    rng = np.random.default_rng(seed)
    steps = 200
    actions = np.stack([rng.uniform(-0.3, 0.3, steps), rng.uniform(0.2, 0.6, steps),
                        np.zeros(steps)], axis=1).astype(np.float32)
    return Demonstration(track_seed=0, start=NOMINAL_START,
                         tiles=rng.uniform(-1, 1, (steps, 8, 7)).astype(np.float32),
                         indicators=rng.uniform(-1, 1, (steps, 7)).astype(np.float32),
                         actions=actions, source="teacher:load").to_npz()


async def _enrol(api: httpx.AsyncClient, url: str, study_id: int, index: int) -> Participant:
    condition = "interpret" if index % 2 == 0 else "baseline"
    enrolled = (await api.post(f"/studies/{study_id}/participants",
                               json={"label": f"load-{index}", "condition": condition})).json()
    joined = (await api.post("/join", json={"join_code": enrolled["join_code"]})).json()
    client = httpx.AsyncClient(base_url=url + "/api/v1", timeout=60.0,
                               headers={"Authorization": f"Bearer {joined['token']}"})
    if condition == "interpret":
        for text in ("stay in the middle of the road", "slow down before sharp turns"):
            (await client.post("/instructions", json={"text": text})).raise_for_status()
    (await client.post("/demonstrations", content=_demo_npz(index))).raise_for_status()
    return Participant(joined["participant_id"], condition, client)


async def _timed(client: httpx.AsyncClient, path: str, report: LoadReport, key: str,
                 into: dict[str, list[float]]) -> None:
    began = time.perf_counter()
    response = await client.get(path)
    elapsed = (time.perf_counter() - began) * 1000.0
    if response.status_code >= 400:
        report.failures.append(f"GET {path}: {response.status_code}")
        return
    into.setdefault(key, []).append(elapsed)


async def _reads(people: list[Participant], health: httpx.AsyncClient, rounds: int,
                 think_s: float, report: LoadReport, deadline: float,
                 until: asyncio.Event | None = None) -> None:
    """`rounds` rounds of reads per participant; with `until`, rounds until it is set."""
    into = report.latencies_ms if until is None else report.busy_latencies_ms

    def more(round_index: int) -> bool:
        return round_index < rounds if until is None else not until.is_set()

    async def one_user(index: int, person: Participant) -> None:
        # Staggered starts, as people do not all click at the same instant.
        await asyncio.sleep(think_s * index / max(1, len(people)))
        round_index = 0
        while more(round_index):
            round_index += 1
            for path in (*READ_PATHS, "/health"):
                if time.monotonic() > deadline or (until is not None and until.is_set()):
                    return
                if path == "/instructions" and person.condition != "interpret":
                    continue
                if path == "/health":
                    await _timed(health, path, report, BASELINE, into)
                else:
                    await _timed(person.client, path, report, path, into)
                await asyncio.sleep(think_s)

    await asyncio.gather(*(one_user(i, person) for i, person in enumerate(people)))


def _parse(value: str | None) -> datetime | None:
    return datetime.fromisoformat(value) if value else None


async def _start_latency(person: Participant, job: dict[str, Any], deadline: float) -> float:
    """Seconds from the job's creation until its first stage was claimed by a worker."""
    from interpretrt.jobs.chain import child_id

    created = _parse(job["created_at"])
    while time.monotonic() < deadline:
        for step in ("restructure", "train"):
            response = await person.client.get(f"/jobs/{child_id(job['id'], step)}")
            if response.status_code == 200 and response.json()["started_at"]:
                started = _parse(response.json()["started_at"])
                assert created is not None and started is not None
                return (started - created).total_seconds()
        await asyncio.sleep(0.05)
    raise TimeoutError(f"job {job['id']} did not start before the bench's time limit")


async def _wait_done(person: Participant, job_id: str, deadline: float) -> dict[str, Any]:
    while time.monotonic() < deadline:
        row = (await person.client.get(f"/jobs/{job_id}")).json()
        if row["state"] in ("succeeded", "failed"):
            return row  # type: ignore[no-any-return]
        await asyncio.sleep(0.25)
    raise TimeoutError(f"job {job_id} did not finish before the bench's time limit")


async def _jobs(people: list[Participant], health: httpx.AsyncClient, wave: int,
                think_s: float, report: LoadReport, deadline: float) -> None:
    first = people[1] if len(people) > 1 else people[0]  # a baseline participant: no restructure
    job = (await first.client.post("/train-and-test")).json()
    report.idle_start_s = await _start_latency(first, job, deadline)
    done = await _wait_done(first, job["id"], deadline)
    if done["state"] != "succeeded":
        report.failures.append(f"idle job {job['id']}: {done['error']}")
    chosen = [p for p in people if p is not first][:wave]
    if not chosen:
        return
    began = time.perf_counter()
    jobs = [(p, (await p.client.post("/train-and-test")).json()) for p in chosen]
    wave_done = asyncio.Event()
    busy_reads = asyncio.create_task(
        _reads(people, health, 0, think_s, report, deadline, until=wave_done))
    try:
        report.wave_start_s = list(await asyncio.gather(
            *(_start_latency(p, j, deadline) for p, j in jobs)))
        rows = await asyncio.gather(*(_wait_done(p, j["id"], deadline) for p, j in jobs))
    finally:
        wave_done.set()
        await busy_reads
    report.wave_seconds = time.perf_counter() - began
    report.wave_jobs = len(rows)
    report.failures += [f"wave job {row['id']}: {row['error']}" for row in rows
                        if row["state"] != "succeeded"]


async def run_load(url: str, options: LoadOptions) -> LoadReport:
    report = LoadReport()
    deadline = time.monotonic() + options.max_seconds
    headers = {"Authorization": f"Bearer {options.experimenter_key}"}
    limits = httpx.Limits(max_connections=200)
    async with httpx.AsyncClient(base_url=url + "/api/v1", headers=headers, timeout=60.0,
                                 limits=limits) as api, \
            httpx.AsyncClient(base_url=url, timeout=60.0) as health:
        # unique per run: two runs within one second must not collide on the study's name
        name = f"load-{time.strftime('%Y%m%d-%H%M%S')}-{uuid.uuid4().hex[:6]}"
        created = await api.post("/studies", json={"name": name})
        if created.status_code != 201:
            raise RuntimeError(f"the gateway refused to create the bench's study "
                               f"({created.status_code}): {created.text[:300]}")
        study = created.json()
        people = [await _enrol(api, url, study["id"], i) for i in range(options.participants)]
        try:
            await _reads(people, health, options.read_rounds, options.think_s, report, deadline)
            if options.wave >= 0:
                await _jobs(people, health, options.wave, options.think_s, report, deadline)
        finally:
            await asyncio.gather(*(person.client.aclose() for person in people))
    return report


def _figures(values: Sequence[float], base_p95: float) -> dict[str, float]:
    p95 = percentile(values, 95)
    return {"requests": len(values), "p50_ms": round(percentile(values, 50), 2),
            "p95_ms": round(p95, 2), "p95_over_baseline": round(p95 / base_p95, 2)}


def report_dict(report: LoadReport, options: LoadOptions) -> dict[str, Any]:
    """The figures as one JSON-able object (what `--json` prints)."""
    baseline = report.latencies_ms.get(BASELINE, [])
    base_p95 = percentile(baseline, 95) if baseline else float("nan")
    reads = [v for k, vs in report.latencies_ms.items() if k != BASELINE for v in vs]
    result: dict[str, Any] = {
        "participants": options.participants, "read_rounds": options.read_rounds,
        "think_s": options.think_s,
        "endpoints": {key: _figures(values, base_p95)
                      for key, values in report.latencies_ms.items()},
        "all_reads": None, "read_goal_ms": READ_GOAL_MS,
        "idle_start_s": report.idle_start_s, "wave_jobs": report.wave_jobs,
        "wave_seconds": report.wave_seconds, "wave_start_s": sorted(report.wave_start_s),
        "failures": report.failures,
    }
    if reads:
        result["all_reads"] = {**_figures(reads, base_p95),
                               "meets_goal": percentile(reads, 95) < READ_GOAL_MS}
    if report.wave_seconds:
        result["wave_jobs_per_min"] = round(report.wave_jobs / report.wave_seconds * 60.0, 2)
    busy = _busy_reads(report)
    if busy:
        busy_base = report.busy_latencies_ms.get(BASELINE) or baseline
        result["reads_while_training"] = {
            **_figures(busy, percentile(busy_base, 95) if busy_base else float("nan")),
            "meets_goal": percentile(busy, 95) < READ_GOAL_MS}
    return result


def _busy_reads(report: LoadReport) -> list[float]:
    return [v for k, vs in report.busy_latencies_ms.items() if k != BASELINE for v in vs]


def print_report(report: LoadReport, options: LoadOptions) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    table = Table(title=f"Reads: {options.participants} participants at once, "
                        f"{options.read_rounds} rounds each, {options.think_s:g} s between reads")
    for column in ("endpoint", "requests", "p50 ms", "p95 ms", "p95 / baseline p95"):
        table.add_column(column, justify="left" if column == "endpoint" else "right")
    baseline = report.latencies_ms.get(BASELINE, [])
    base_p95 = percentile(baseline, 95) if baseline else float("nan")
    for key, values in report.latencies_ms.items():
        p95 = percentile(values, 95)
        table.add_row(key, str(len(values)), f"{percentile(values, 50):.1f}", f"{p95:.1f}",
                      f"{p95 / base_p95:.2f}x")
    console.print(table)
    reads = [v for k, vs in report.latencies_ms.items() if k != BASELINE for v in vs]
    if reads:
        p95 = percentile(reads, 95)
        verdict = "meets" if p95 < READ_GOAL_MS else "misses"
        console.print(f"all reads: p50 {percentile(reads, 50):.1f} ms, p95 {p95:.1f} ms "
                      f"({verdict} the 50 ms goal; {p95 / base_p95:.2f}x the /health baseline)")
    if report.idle_start_s is not None:
        verdict = "meets" if report.idle_start_s < 1.0 else "misses"
        console.print(f"train-and-test on idle workers: queued -> started in "
                      f"{report.idle_start_s:.3f} s ({verdict} the 1 s goal)")
    if report.wave_seconds:
        rate = report.wave_jobs / report.wave_seconds * 60.0
        starts = ", ".join(f"{s:.2f}" for s in sorted(report.wave_start_s))
        console.print(f"wave of {report.wave_jobs} train-and-tests: {report.wave_seconds:.1f} s, "
                      f"{rate:.1f} jobs/min; queued -> started (s): {starts}")
        if report.idle_start_s:
            console.print(f"median start in the wave / idle start: "
                          f"{statistics.median(report.wave_start_s) / report.idle_start_s:.1f}x")
    busy = _busy_reads(report)
    if busy:
        p95 = percentile(busy, 95)
        verdict = "meets" if p95 < READ_GOAL_MS else "misses"
        console.print(f"reads while the wave trained: {len(busy)} requests, p50 "
                      f"{percentile(busy, 50):.1f} ms, p95 {p95:.1f} ms ({verdict} the 50 ms goal)")
    for failure in report.failures[:10]:
        console.print(f"[red]failure: {failure}[/red]")


def run_bench(options: LoadOptions, as_json: bool = False) -> int:
    """Run the bench against `options.url`, or against a local system it starts and stops.

    With `as_json` the only thing on stdout is one JSON object; progress goes to stderr."""
    import json

    from rich.console import Console

    from interpretrt.demo.api import gateway_answers
    from interpretrt.demo.runner import DemoOptions, running_system

    check_loopback(options.url)
    if not gateway_answers(options.url):
        # Children inherit the environment: cut training short for the system started here.
        os.environ.setdefault("INTERPRET_JOBS_TRAIN_BATCHES", str(options.train_batches))
        os.environ.setdefault("INTERPRET_JOBS_ROLLOUT_MAX_STEPS", "300")
    demo_options = DemoOptions(url=options.url, start_system=options.start_system)
    with running_system(demo_options, Console(stderr=as_json)) as url:
        check_loopback(url)
        report = asyncio.run(run_load(url, options))
    if as_json:
        print(json.dumps(report_dict(report, options)))
    else:
        print_report(report, options)
    return 1 if report.failures else 0
