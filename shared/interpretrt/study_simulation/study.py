"""The experimenter's side of a simulated study, over the REST API: create the study with the
paper's protocol, enrol the participants (the server assigns the conditions), wait for every
submitted agent's evaluation, download the analysis export and a snapshot of the store's view.
"""

from __future__ import annotations

import asyncio
import time
import uuid
from typing import Any

from interpretrt.study_simulation.client import ApiClient, StepFailed
from interpretrt.study_simulation.profiles import Profile

#: The quick protocol: the paper's, with a practice gate of one pass in at most 2 laps, the
#: bonus from 2 starts instead of 5 and the quick evaluation suite (a few runs per condition
#: instead of 518). Everything else, the test drives' length included, stays the paper's.
QUICK_PROTOCOL: dict[str, Any] = {"evaluation_profile": "quick",
                                  "practice": {"passes_in_row": 1, "max_attempts": 2},
                                  "bonus": {"starts": 2}}
EVALUATION_POLL_S = 3.0


def protocol_for(quick: bool) -> dict[str, Any]:
    """`{}` is the paper's protocol: every default of the store's `ProtocolSettings`."""
    return dict(QUICK_PROTOCOL) if quick else {}


def block_size_for(participants: int) -> int:
    """A block size the study's size fills evenly, so the groups end equal (34 = 17 blocks
    of 2; 4 = one block of 4)."""
    return 4 if participants % 4 == 0 else 2


async def create_study(api: ApiClient, participants: int, quick: bool, seed: int) -> dict[str, Any]:
    name = f"simulated-{time.strftime('%Y%m%d-%H%M%S')}-{uuid.uuid4().hex[:6]}"
    body = {"name": name, "description": f"interpret study simulate: {participants} scripted "
            f"participants, seed {seed}{', quick' if quick else ''}",
            "assignment": "blocked", "block_size": block_size_for(participants),
            "min_tests": 4, "seed": seed, "protocol": protocol_for(quick)}
    return dict(await api.post("creating the study", "/studies", body))


async def enrol(api: ApiClient, study_id: int, profiles: list[Profile]) -> list[str]:
    """Join codes in profile order. Participants who will decline get their condition set by
    hand (alternating): an override takes no assignment slot, so the others stay balanced."""
    codes = []
    overrides = 0
    for profile in profiles:
        body: dict[str, Any] = {"label": profile.label}
        if profile.declines:
            body["condition"] = ("interpret", "baseline")[overrides % 2]
            overrides += 1
        row = await api.post(f"enrolling {profile.label}", f"/studies/{study_id}/participants",
                             body)
        codes.append(str(row["join_code"]))
    return codes


async def wait_for_evaluations(api: ApiClient, job_ids: list[str],
                               timeout_s: float) -> tuple[list[str], list[dict[str, Any]]]:
    """Wait until every evaluation job finished: the errors of those that failed, and the
    final job rows (for their queue and run times)."""
    deadline = time.monotonic() + timeout_s
    pending = set(job_ids)
    failures: list[str] = []
    rows: list[dict[str, Any]] = []
    while pending:
        if time.monotonic() > deadline:
            raise StepFailed(api.who, "waiting for the evaluations",
                             f"{len(pending)} evaluation job(s) unfinished after "
                             f"{timeout_s:.0f} s: {sorted(pending)[:5]}")
        for job_id in sorted(pending):
            row = await api.get("waiting for the evaluations", f"/admin/jobs/{job_id}")
            if row["state"] == "failed":
                failures.append(f"evaluation job {job_id} failed: {row.get('error')}")
            if row["state"] in ("succeeded", "failed"):
                pending.discard(job_id)
                rows.append(row)
        if pending:
            await asyncio.sleep(EVALUATION_POLL_S)
    return failures, rows


async def download_export(api: ApiClient, study_id: int) -> bytes:
    data = await api.get("downloading the analysis export",
                         f"/admin/studies/{study_id}/export/analysis.zip")
    if not isinstance(data, bytes):
        raise StepFailed(api.who, "downloading the analysis export",
                         f"expected a zip, got {type(data).__name__}")
    return data


async def store_snapshot(api: ApiClient, study_id: int) -> dict[str, Any]:
    """What the store holds about the study's participants, seen as the experimenter."""
    study, participants, overview = await asyncio.gather(
        api.get("reading the study", f"/studies/{study_id}"),
        api.get("listing the participants", f"/studies/{study_id}/participants"),
        api.get("reading the overview", f"/admin/studies/{study_id}/overview"))
    return {"study": study, "participants": participants, "overview": overview}
