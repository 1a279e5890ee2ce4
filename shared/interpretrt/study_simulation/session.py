"""What one simulated participant carries through the study: their client, their settings, and
the record of what they did (`Outcome`), which the runner reports and the tests check against
the store.
"""

from __future__ import annotations

import time
from collections.abc import Awaitable, Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from interpretrt.study_simulation.client import ApiClient
from interpretrt.study_simulation.driver import DrivingSkill
from interpretrt.study_simulation.profiles import Profile
from interpretrt.study_simulation.questionnaire import Experience

#: Records one demonstration off the event loop: (skill, track, start dict, seed, max steps,
#: stop after) -> npz bytes.
Recorder = Callable[[DrivingSkill, int, dict[str, Any], int, int, int | None], Awaitable[bytes]]
#: Tells the progress display that a participant finished a phase.
PhaseDone = Callable[[str], None]


@dataclass(frozen=True)
class Timeouts:
    """Seconds each kind of wait may take before it fails, saying what it waited for."""

    request_s: float = 180.0
    socket_s: float = 60.0
    #: One train-and-test, from queued to succeeded (a long queue of 34 participants included).
    job_s: float = 1800.0
    #: From the submission to the bonus being known.
    bonus_s: float = 3600.0
    #: From the last submission to every evaluation job finished.
    evaluations_s: float = 7200.0


@dataclass
class Outcome:
    """What one participant did, as they saw it; `to_dict()` goes into the JSON report."""

    label: str
    archetype: str
    participant_id: int | None = None
    condition: str | None = None
    stage: str | None = None
    practice_attempts: int = 0
    practice_passed: bool | None = None
    instructions: list[str] = field(default_factory=list)
    demonstrations: int = 0
    live_demonstrations: int = 0
    discarded: int = 0
    demo_steps_used: int = 0
    trials: list[float | None] = field(default_factory=list)
    tests: list[float | None] = field(default_factory=list)
    tested_count: int = 0
    submitted_trial: int | None = None
    evaluation_job_id: str | None = None
    bonus: float | None = None
    bonus_eas: float | None = None
    sus_sum: float | None = None
    failed_jobs: int = 0
    #: The errors of the failed train-and-tests (each was tried again).
    job_errors: list[str] = field(default_factory=list)
    #: Requests the server failed (5xx) or left unanswered, each tried again after a pause.
    retried_requests: list[str] = field(default_factory=list)
    #: Each train-and-test's seconds per stage (restructure, train, test), as the job reports.
    job_stages: list[dict[str, float]] = field(default_factory=list)
    #: Seconds each test drive took to answer (the gateway runs it while the request waits).
    test_seconds: list[float] = field(default_factory=list)
    error: str | None = None
    seconds: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {key: value for key, value in vars(self).items()}


@dataclass
class Session:
    """One participant's client and state while the protocol runs."""

    profile: Profile
    api: ApiClient
    base_url: str
    token: str
    participant_id: int
    condition: str
    recorder: Recorder
    timeouts: Timeouts
    phase_done: PhaseDone
    outcome: Outcome
    experience: Experience = field(default_factory=Experience)
    #: The driver's skill now: it grows during the practice.
    skill: DrivingSkill | None = None
    #: The study's track (learned from the first live drive on it).
    track_seed: int | None = None
    #: A counter for seeds of this participant's drives, so every drive differs.
    drives: int = 0

    @property
    def who(self) -> str:
        return self.api.who

    def next_seed(self) -> int:
        self.drives += 1
        return self.profile.seed * 1000 + self.drives

    @contextmanager
    def phase(self, name: str) -> Iterator[None]:
        """Time a phase into the outcome, and report it done to the progress display."""
        began = time.perf_counter()
        yield
        self.outcome.seconds[name] = round(time.perf_counter() - began, 2)
        self.phase_done(name)
