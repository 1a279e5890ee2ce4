"""What a browser test needs made before its page opens, made through the REST API: a study,
participants enrolled in it, and a participant taught (instructions, a demonstration, trained
and tested) — so each test builds its own state instead of inheriting an earlier test's."""

from __future__ import annotations

import time
import uuid
from typing import Any

import httpx
import pytest

from tests.support.factories import demonstration
from tests.web.system import EXPERIMENTER_KEY, WebSystem

BOSS = {"Authorization": f"Bearer {EXPERIMENTER_KEY}"}
#: A train-and-test with the stack's small budget takes 20-60 s; a loaded machine triples it.
JOB_TIMEOUT_S = 300
#: The start of the extra test drives ("Watch the agent" in the browser).
WATCHED_START = {"tile": 20, "lateral_offset": 0.05, "speed": 30.0}


def api(system: WebSystem) -> str:
    return system.url + "/api/v1"


def unique(name: str) -> str:
    return f"{name} {uuid.uuid4().hex[:6]}"


def new_study(system: WebSystem, name: str) -> int:
    """A teaching-only study (no protocol: participants teach as soon as they join)."""
    created = httpx.post(f"{api(system)}/studies", headers=BOSS, json={"name": name})
    created.raise_for_status()
    return int(created.json()["id"])


def enrol(system: WebSystem, study_id: int, label: str, condition: str) -> str:
    """Enrol a participant; returns the join code."""
    enrolled = httpx.post(f"{api(system)}/studies/{study_id}/participants", headers=BOSS,
                          json={"label": label, "condition": condition})
    enrolled.raise_for_status()
    return str(enrolled.json()["join_code"])


def wait_job(api_url: str, me: dict[str, str], job_id: str) -> dict[str, Any]:
    """The job once it succeeded (a failed or cancelled one fails the test), polled through the
    public API at `api_url` (`api(system)`)."""
    deadline = time.monotonic() + JOB_TIMEOUT_S
    while time.monotonic() < deadline:
        job = httpx.get(f"{api_url}/jobs/{job_id}", headers=me).json()
        if job["state"] in ("succeeded", "failed", "cancelled"):
            assert job["state"] == "succeeded", f"job {job_id} ended {job['state']}: {job}"
            return dict(job)
        time.sleep(1)
    pytest.fail(f"job {job_id} did not end within {JOB_TIMEOUT_S} s")


def teach(system: WebSystem, join_code: str, instructions: list[str], tests: int = 1,
          submit: bool = False) -> dict[str, str]:
    """Join as the participant, add `instructions` and a demonstration, train and test, drive
    `tests - 1` more test drives and (when asked) submit; returns the participant's headers.
    The browser may join with the same code afterwards (joining again issues a new token)."""
    base = api(system)
    joined = httpx.post(f"{base}/join", json={"join_code": join_code})
    joined.raise_for_status()
    me = {"Authorization": f"Bearer {joined.json()['token']}"}
    for text in instructions:
        httpx.post(f"{base}/instructions", headers=me, json={"text": text}).raise_for_status()
    httpx.post(f"{base}/demonstrations", content=demonstration(60, seed=60).to_npz(),
               headers={**me, "Content-Type": "application/octet-stream"}).raise_for_status()
    job = httpx.post(f"{base}/train-and-test", headers=me, json={})
    job.raise_for_status()
    wait_job(api(system), me, job.json()["id"])
    for _ in range(tests - 1):
        httpx.post(f"{base}/rollouts", headers=me, timeout=JOB_TIMEOUT_S,
                   json={"start": WATCHED_START, "max_steps": 250}).raise_for_status()
    if submit:
        httpx.post(f"{base}/submit", headers=me, json={}).raise_for_status()
    return me
