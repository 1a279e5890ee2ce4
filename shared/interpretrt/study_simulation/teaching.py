"""The teaching stage of one simulated participant: trials of instruct → demonstrate → train and
test → watch more tests, then the choice of the trial to submit.

Each trial follows the profile's plan. The InterPReT condition types the next of the person's own
instructions (and may set an earlier one aside). Both conditions demonstrate: the first drive
live over the WebSocket on the study's track (as the driving page records it), later ones
recorded by the same driver locally and uploaded (the same data, much cheaper). After a test
drive that went badly the next demonstration starts where it did, as the paper saw participants
give targeted demonstrations. A drive that spent long on the grass may be discarded, but never
the last used one, since training needs at least one.
"""

from __future__ import annotations

import asyncio
import time
from typing import Any

import numpy as np

from interpretrt.carracing.start import NOMINAL_START, StartConfig
from interpretrt.study_simulation.client import StepFailed
from interpretrt.study_simulation.driver import LaypersonDriver
from interpretrt.study_simulation.live import drive_live
from interpretrt.study_simulation.session import Session

#: A test drive below this average speed makes the next demonstration start where it started.
WEAK_TEST = 35.0
JOB_POLL_S = 1.5
#: Tries of one train-and-test before the participant gives up, and the pause before the n-th
#: retry (n x this many seconds).
TRAIN_ATTEMPTS = 3
RETRY_PAUSE_S = 20.0
#: Tries of one test drive that the server failed (5xx) or did not answer.
TEST_TRIES = 3
TERMINAL = ("succeeded", "failed")


def _own_start(rng: np.random.Generator) -> StartConfig:
    """A start a person might pick: somewhere on the lap, near the centre, at some speed."""
    return StartConfig(fraction=round(float(rng.uniform(0.02, 0.98)), 3),
                       lateral_offset=round(float(rng.uniform(-0.06, 0.06)), 3),
                       speed=float(rng.choice([0.0, 20.0, 30.0, 40.0])))


async def teach(s: Session) -> None:
    """Every trial of the plan, then tests up to the study's minimum."""
    rng = np.random.default_rng([s.profile.seed, 3])
    weak: list[StartConfig] = []
    me = await s.api.get("teaching: reading /me", "/me")
    min_tests = int(me["min_tests"])
    plan = s.profile.plan
    for trial in range(plan.trials):
        step = f"teaching, trial {trial + 1}"
        if s.condition == "interpret":
            await _instruct(s, trial, step)
        for _ in range(plan.demos_per_trial[trial]):
            start = weak.pop(0) if weak else (NOMINAL_START if s.outcome.demonstrations == 0
                                              else _own_start(rng))
            await _demonstrate(s, start, step)
        await train_and_test(s, step)
        for _ in range(plan.tests_per_trial):
            await _test(s, _own_start(rng), step, weak)
    while s.outcome.tested_count < min_tests:
        await _test(s, _own_start(rng), "teaching, final tests", weak)
    used = await s.api.get("teaching: listing demonstrations", "/demonstrations", used="true")
    s.outcome.demo_steps_used = sum(int(item["length"]) for item in used)


async def _instruct(s: Session, trial: int, step: str) -> None:
    plan = s.profile.plan
    if plan.set_aside_before == trial:
        listed = await s.api.get(f"{step}: listing instructions", "/instructions", used="true")
        if len(listed) > 1:
            await s.api.patch(f"{step}: setting an instruction aside",
                              f"/instructions/{listed[0]['id']}", {"used": False})
    typed = len(s.outcome.instructions)
    for text in s.profile.instructions[typed:typed + plan.instructions_per_trial[trial]]:
        await s.api.post(f"{step}: adding the instruction {text!r}", "/instructions",
                         {"text": text})
        s.outcome.instructions.append(text)


async def _demonstrate(s: Session, start: StartConfig, step: str) -> None:
    plan = s.profile.plan
    assert s.skill is not None
    stop_after = plan.demo_steps if plan.demo_steps < 1000 else None
    where = f"{step}: demonstration {s.outcome.demonstrations + 1} from {start.to_dict()}"
    if s.track_seed is None:  # the first drive: live, on the study's track
        drive = await drive_live(s.base_url, s.token, LaypersonDriver(s.skill, stop_after),
                                 who=s.who, step=f"{where} (live)", seed=s.next_seed(),
                                 start=start, timeout_s=s.timeouts.socket_s)
        record = drive.stopped.get("stored_demonstration")
        if record is None:
            raise StepFailed(s.who, f"{where} (live)", "the gateway stored no demonstration: "
                             f"{drive.stopped.get('store_error')}")
        s.track_seed = drive.track_seed
        s.outcome.live_demonstrations += 1
    else:
        npz = await s.recorder(s.skill, s.track_seed, start.to_dict(), s.next_seed(), 1000,
                               stop_after)
        record = await s.api.upload(f"{where} (upload)", "/demonstrations", npz)
    s.outcome.demonstrations += 1
    await _maybe_discard(s, record, where)


async def _maybe_discard(s: Session, record: dict[str, Any], where: str) -> None:
    limit = s.profile.plan.discard_off_track_s
    off_track = float((record.get("metrics") or {}).get("off_track_s") or 0.0)
    if not limit or off_track <= limit:
        return
    used = await s.api.get(f"{where}: listing demonstrations", "/demonstrations", used="true")
    if sum(1 for item in used if item["id"] != record["id"]) == 0:
        return  # the only used one: training needs it
    await s.api.post(f"{where}: discarding it ({off_track:.1f} s on the grass)",
                     f"/demonstrations/{record['id']}/discard")
    s.outcome.discarded += 1


async def wait_job(s: Session, job_id: str, step: str, timeout_s: float) -> dict[str, Any]:
    """Poll the job until it succeeds or fails; a timeout says where the job stood."""
    deadline = time.monotonic() + timeout_s
    row: dict[str, Any] = {}
    while time.monotonic() < deadline:
        row = await s.api.get(f"{step}: following job {job_id}", f"/jobs/{job_id}")
        if row["state"] in TERMINAL:
            return row
        await asyncio.sleep(JOB_POLL_S)
    raise StepFailed(s.who, step, f"job {job_id} did not finish within {timeout_s:.0f} s "
                     f"(last seen {row.get('state')}, stage {row.get('stage')}, "
                     f"progress {row.get('progress')})")


async def train_and_test(s: Session, step: str) -> None:
    """One train-and-test. A failed job is tried again after a pause, as a person would press
    the button again after reading the error (the errors are kept in the outcome)."""
    for attempt in range(1, TRAIN_ATTEMPTS + 1):
        job = await s.api.post(f"{step}: starting train-and-test", "/train-and-test", {})
        row = await wait_job(s, job["id"], f"{step}: train-and-test", s.timeouts.job_s)
        if row["state"] == "succeeded":
            s.outcome.job_stages.append({name: round(float(seconds), 2) for name, seconds
                                         in (row.get("stage_timings") or {}).items()})
            break
        s.outcome.failed_jobs += 1
        s.outcome.job_errors.append(f"{step}, job {job['id']}: {row.get('error')}")
        s.experience.failed_jobs += 1
        if attempt == TRAIN_ATTEMPTS:
            raise StepFailed(s.who, f"{step}: train-and-test", f"job {job['id']} failed, "
                             f"{TRAIN_ATTEMPTS} tries in all; last error: {row.get('error')}")
        await asyncio.sleep(RETRY_PAUSE_S * attempt)
    history = await s.api.get(f"{step}: reading the history", "/history")
    eas = history[-1]["nominal_eas"] if history else None
    s.outcome.trials.append(eas)
    if eas is not None:
        s.experience.agent_speeds.append(float(eas))
    me = await s.api.get(f"{step}: reading /me", "/me")
    s.outcome.tested_count = int(me["tested_count"])


async def _test(s: Session, start: StartConfig, step: str, weak: list[StartConfig]) -> None:
    began = time.perf_counter()
    drive = await s.api.call_with_retries(
        f"{step}: test drive from {start.to_dict()}", "POST", "/rollouts", tries=TEST_TRIES,
        pause_s=RETRY_PAUSE_S, retried=s.outcome.retried_requests,
        json={"start": start.to_dict(), "max_steps": 1000})
    s.outcome.test_seconds.append(round(time.perf_counter() - began, 2))
    eas = drive.get("eas")
    s.outcome.tests.append(eas)
    s.outcome.tested_count = int(drive["tested_count"])
    if eas is not None:
        s.experience.agent_speeds.append(float(eas))
        if eas < WEAK_TEST:
            weak.append(start)


async def submit(s: Session) -> dict[str, Any]:
    """Submit the profile's choice of trial: the best nominal one, or the latest."""
    history = await s.api.get("submit: reading the history", "/history")
    if not history:
        raise StepFailed(s.who, "submit", "there is no trial to submit")
    if s.profile.plan.submit == "best":
        entry = max(history, key=lambda item: -1.0 if item["nominal_eas"] is None
                    else float(item["nominal_eas"]))
    else:
        entry = history[-1]
    answer = await s.api.post(f"submit: trial {history.index(entry) + 1} "
                              f"({s.profile.plan.submit})", "/submit",
                              {"history_entry_id": entry["id"]})
    s.outcome.submitted_trial = answer.get("trial")
    s.outcome.evaluation_job_id = answer.get("evaluation_job_id")
    return dict(answer)
