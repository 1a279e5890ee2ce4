"""The simulated lab of `interpret bench load`: participants who read their pages as the web UI
does, and press train-and-test at a pace, each on its own clock.

What a page costs is what its JS asks for (services/gateway/.../web/static/js/pages/):

- home: `/me`, then `/protocol`, then at once `/demonstrations`, `/history` (and
  `/instructions` with `/instructions/status` in the InterPReT condition), then every
  demonstration's npz and every test drive's trajectory for the thumbnails. The page keeps
  them for its own lifetime only; the browser keeps them as their caching headers allow
  (`gateway.recording_cache`: a demonstration asked for by its sha256 for good, a trajectory
  until it revalidates it with `If-None-Match`), and so does each participant's `BrowserCache`;
- strategy (InterPReT, once trained): `/me`, `/protocol`, then `/strategy` with
  `/policies/{id}`; a baseline participant has no strategy page and loads home instead;
- watch a test drive: `/me`, `/protocol`, the drive's trajectory;
- while a train-and-test runs, the home page follows `/jobs/{id}/events` (server-sent events,
  one stream held open) and, when it ends, reads `/me`, `/history` and the new trajectory.

Nothing polls on a timer: a page view is a person opening or reloading a page, after a think
time. Train-and-test is pressed again a drawn interval after the last press, never while the
last job runs (the page disables the button), so a system that falls behind slows the arrivals
down as it would slow a real lab.
"""

from __future__ import annotations

import asyncio
import json
import random
import time
from collections.abc import Awaitable, Callable, Coroutine
from dataclasses import dataclass, field
from typing import Any

import httpx
from httpx_sse import SSEError, aconnect_sse

from interpretrt.jobs.event_stream import END, frame_data, parse_frame

#: (page, weight) of the page views; a page a participant cannot see falls back to home.
PAGE_MIX = (("home", 0.6), ("strategy", 0.2), ("watch", 0.2))
#: Instructions the InterPReT participants type, one more before some train-and-tests.
INSTRUCTIONS = ("stay in the middle of the road", "slow down before sharp turns",
                "go faster on the straights", "brake before the corner, not in it",
                "steer gently when the road is straight", "keep a steady speed")
#: Seconds a person reads the result before pressing again, at the earliest.
READ_RESULT_S = (5.0, 15.0)


@dataclass(frozen=True)
class Pace:
    """How often each participant asks for a train-and-test: an interval drawn per press."""

    name: str
    interval_s: tuple[float, float]


STUDY_PACE = Pace("study", (120.0, 240.0))
STRESS_PACE = Pace("stress", (30.0, 60.0))


@dataclass
class JobRecord:
    participant: int
    job_id: str
    phase: str
    pressed: float
    ended: float | None = None
    row: dict[str, Any] | None = None
    #: Server-sent events received while following it (snapshot and end included).
    events: int = 0
    #: Streams opened to follow it (more than one: the stream ended before the job did).
    streams: int = 0


@dataclass
class BrowserCache:
    """What a browser keeps of a participant's answers, by URL: the answers with an `ETag` or
    `immutable` (the recordings), and nothing else (the JSON reads carry neither)."""

    #: path -> (ETag or None, may be used without asking, body)
    kept: dict[str, tuple[str | None, bool, bytes]] = field(default_factory=dict)

    def fresh(self, path: str) -> bytes | None:
        entry = self.kept.get(path)
        return entry[2] if entry and entry[1] else None

    def validator(self, path: str) -> dict[str, str]:
        entry = self.kept.get(path)
        return {"If-None-Match": entry[0]} if entry and entry[0] else {}

    def answer(self, path: str, response: httpx.Response) -> bytes:
        """The body to use: the kept one for a 304, else the response's (kept if it may be)."""
        if response.status_code == 304:
            return self.kept[path][2]
        control = response.headers.get("cache-control", "")
        etag = response.headers.get("etag")
        if "no-store" not in control and (etag or "immutable" in control):
            self.kept[path] = (etag, "immutable" in control, response.content)
        return response.content


class Recorder:
    """Every read's latency by phase and route, every page view's by phase and page."""

    def __init__(self) -> None:
        self.phase = "setup"
        self.reads: dict[tuple[str, str], list[float]] = {}
        self.pages: dict[tuple[str, str], list[float]] = {}
        self.failures: list[str] = []
        self.jobs: list[JobRecord] = []
        self.recording = True
        #: Reads sent again after the connection dropped, by phase.
        self.retries: dict[str, int] = {}
        #: Reads the browser answered from its cache without asking, and 304s, by phase.
        self.cache_hits: dict[str, int] = {}
        self.not_modified: dict[str, int] = {}

    def _count(self, counts: dict[str, int]) -> None:
        counts[self.phase] = counts.get(self.phase, 0) + 1

    async def get(self, client: httpx.AsyncClient, path: str, route: str,
                  as_bytes: bool = False, cache: BrowserCache | None = None) -> Any:
        if cache is not None and (kept := cache.fresh(path)) is not None:
            self._count(self.cache_hits)
            return kept
        headers = cache.validator(path) if cache is not None else {}
        began = time.perf_counter()
        try:
            try:
                response = await client.get(path, headers=headers)
            except (httpx.ReadError, httpx.RemoteProtocolError):
                # A kept-alive connection the server closed as it was reused: a browser sends
                # an idempotent request again on a new one, and so does the bench (counted).
                self._count(self.retries)
                response = await client.get(path, headers=headers)
        except httpx.HTTPError as error:
            self.failures.append(f"{self.phase}: GET {route}: {type(error).__name__}: {error}")
            return None
        elapsed = (time.perf_counter() - began) * 1000.0
        if response.status_code >= 400:
            self.failures.append(f"{self.phase}: GET {route}: {response.status_code} "
                                 f"{response.text[:200]}")
            return None
        if self.recording:
            self.reads.setdefault((self.phase, route), []).append(elapsed)
        if cache is not None:
            if response.status_code == 304:
                self._count(self.not_modified)
            body = cache.answer(path, response)
            return body if as_bytes else json.loads(body)
        return response.content if as_bytes else response.json()

    def page(self, page: str, began: float) -> None:
        if self.recording:
            self.pages.setdefault((self.phase, page), []).append(
                (time.perf_counter() - began) * 1000.0)


@dataclass
class LabParticipant:
    index: int
    participant_id: int
    condition: str
    client: httpx.AsyncClient
    rng: random.Random
    history: list[dict[str, Any]] = field(default_factory=list)
    me: dict[str, Any] = field(default_factory=dict)
    job: JobRecord | None = None
    instructions_given: int = 0
    #: The participant's browser's cache, kept across page loads as a browser keeps it.
    cache: BrowserCache = field(default_factory=BrowserCache)

    @property
    def interpret(self) -> bool:
        return self.condition == "interpret"


# --- page views ----------------------------------------------------------------------------
async def _enter(p: LabParticipant, rec: Recorder) -> None:
    me = await rec.get(p.client, "/me", "/me")
    if me is not None:
        p.me = me
    await rec.get(p.client, "/protocol", "/protocol")


async def home(p: LabParticipant, rec: Recorder) -> None:
    began = time.perf_counter()
    await _enter(p, rec)
    reads: list[Awaitable[Any]] = [rec.get(p.client, "/demonstrations", "/demonstrations"),
                                   rec.get(p.client, "/history", "/history")]
    if p.interpret:
        reads += [rec.get(p.client, "/instructions", "/instructions"),
                  rec.get(p.client, "/instructions/status", "/instructions/status")]
    demos, history, *_ = await asyncio.gather(*reads)
    if history is not None:
        p.history = history
    thumbnails = [rec.get(p.client, f"/demonstrations/{d['id']}/npz?v={d['sha256']}",
                          "/demonstrations/{id}/npz", as_bytes=True, cache=p.cache)
                  for d in demos or []]
    thumbnails += [_trajectory(p, rec, h["rollout_id"]) for h in p.history if h.get("rollout_id")]
    await asyncio.gather(*thumbnails)
    rec.page("home", began)


def _trajectory(p: LabParticipant, rec: Recorder,
                rollout_id: int) -> Coroutine[Any, Any, Any]:
    return rec.get(p.client, f"/rollouts/{rollout_id}/trajectory", "/rollouts/{id}/trajectory",
                   as_bytes=True, cache=p.cache)


async def strategy(p: LabParticipant, rec: Recorder) -> None:
    began = time.perf_counter()
    await _enter(p, rec)
    policy = p.me.get("current_policy_id")
    if policy is not None:
        await asyncio.gather(rec.get(p.client, "/strategy", "/strategy"),
                             rec.get(p.client, f"/policies/{policy}", "/policies/{id}"))
    rec.page("strategy", began)


async def watch(p: LabParticipant, rec: Recorder) -> None:
    began = time.perf_counter()
    await _enter(p, rec)
    drives = [h["rollout_id"] for h in p.history if h.get("rollout_id")]
    if drives:
        await _trajectory(p, rec, p.rng.choice(drives))
    rec.page("watch", began)


def next_page(p: LabParticipant) -> Callable[[LabParticipant, Recorder], Awaitable[None]]:
    names = [name for name, _ in PAGE_MIX]
    name = p.rng.choices(names, weights=[weight for _, weight in PAGE_MIX])[0]
    if name == "strategy" and (not p.interpret or p.me.get("current_policy_id") is None):
        name = "home"
    if name == "watch" and not any(h.get("rollout_id") for h in p.history):
        name = "home"
    return {"home": home, "strategy": strategy, "watch": watch}[name]


async def read_pages(p: LabParticipant, rec: Recorder, think_s: tuple[float, float],
                     until: float) -> None:
    """Page after page, a think time apart, until the monotonic time `until`."""
    await asyncio.sleep(p.rng.uniform(0.0, think_s[1]))  # people do not click in lockstep
    while time.monotonic() < until:
        await next_page(p)(p, rec)
        await asyncio.sleep(p.rng.uniform(*think_s))


# --- train-and-test ------------------------------------------------------------------------
async def _change_instructions(p: LabParticipant, rec: Recorder) -> None:
    """Half the time, type one more instruction (the restructurer then runs again)."""
    if not p.interpret or p.instructions_given >= len(INSTRUCTIONS) or p.rng.random() < 0.5:
        return
    text = INSTRUCTIONS[p.instructions_given]
    p.instructions_given += 1
    response = await p.client.post("/instructions", json={"text": text})
    if response.status_code >= 400 and response.status_code != 409:  # 409: typed it already
        rec.failures.append(f"{rec.phase}: POST /instructions: {response.status_code} "
                            f"{response.text[:200]}")


async def follow(p: LabParticipant, record: JobRecord, until: float) -> dict[str, Any] | None:
    """Follow the job's event stream to its `end`, opening it again if it closes early."""
    while time.monotonic() < until:
        record.streams += 1
        try:
            async with aconnect_sse(p.client, "GET", f"/jobs/{record.job_id}/events",
                                    timeout=httpx.Timeout(30.0, read=60.0)) as source:
                response = source.response
                if response.status_code != 200:
                    await response.aread()
                    raise RuntimeError(f"{response.status_code} {response.text[:200]}")
                async for event in source.aiter_sse():
                    if not event.data:  # a block with only `retry:` or `id:`
                        continue
                    record.events += 1
                    frame = parse_frame(event.event, event.data)
                    if frame.event == END:
                        return frame_data(frame)
        except (httpx.HTTPError, SSEError, RuntimeError) as error:
            await asyncio.sleep(1.0)
            if time.monotonic() >= until:
                raise RuntimeError(f"job {record.job_id}: its event stream failed: "
                                   f"{error}") from error
    return None


async def _after_job(p: LabParticipant, rec: Recorder) -> None:
    """What the home page reads when a job ends: `/me`, `/history`, the new trajectory."""
    began = time.perf_counter()
    me, history = await asyncio.gather(rec.get(p.client, "/me", "/me"),
                                       rec.get(p.client, "/history", "/history"))
    if me is not None:
        p.me = me
    if history:
        p.history = history
        if history[-1].get("rollout_id"):
            await _trajectory(p, rec, history[-1]["rollout_id"])
    rec.page("after a job", began)


async def train_and_test(p: LabParticipant, rec: Recorder, phase: str,
                         until: float) -> JobRecord | None:
    """Press train-and-test and follow the job to its end (or `until`)."""
    await _change_instructions(p, rec)
    pressed = time.monotonic()
    response = await p.client.post("/train-and-test", json={})
    if response.status_code == 409 and "job_active" in response.text:
        body = response.json()["error"]["details"]
        job_id = body["job_id"]
    elif response.status_code != 202:
        rec.failures.append(f"{phase}: POST /train-and-test: {response.status_code} "
                            f"{response.text[:200]}")
        return None
    else:
        job_id = response.json()["id"]
    record = JobRecord(p.participant_id, job_id, phase, pressed)
    rec.jobs.append(record)
    p.job = record
    try:
        record.row = await follow(p, record, until)
    except RuntimeError as error:
        rec.failures.append(f"{phase}: {error}")
    record.ended = time.monotonic()
    p.job = None
    if record.row is not None:
        await _after_job(p, rec)
    return record


async def press_at_pace(p: LabParticipant, rec: Recorder, pace: Pace, until: float,
                        drain_until: float, label: str | None = None) -> None:
    """Train-and-tests at `pace` until `until`; the last one is followed until `drain_until`.
    The jobs are recorded under `label` (default: the pace's name)."""
    low, high = pace.interval_s
    # The first presses are spread over one interval, so arrivals are steady from the start.
    next_press = time.monotonic() + p.rng.uniform(0.0, high)
    while True:
        await asyncio.sleep(max(0.0, next_press - time.monotonic()))
        if time.monotonic() >= until:
            return
        pressed = time.monotonic()
        await train_and_test(p, rec, label or pace.name, drain_until)
        next_press = max(pressed + p.rng.uniform(low, high),
                         time.monotonic() + p.rng.uniform(*READ_RESULT_S))
