"""The experimenter's live view of a study and its export: the overview, the job queue, CSV
tables and the demonstrations as a Minari-layout dataset in a zip.

Everything here only reads the store. The overview asks the store four questions per participant
(instructions, demonstrations, history, jobs), all in flight at once under a small cap so a large
study does not flood the store; the store offers no study-wide listing of those rows. Exports
stream: CSV rows go out participant by participant, and the zip is written one demonstration at
a time, so memory holds one demonstration's arrays, never the study's.
"""

from __future__ import annotations

import asyncio
import csv
import io
import json
import zipfile
from collections.abc import AsyncIterator, Awaitable, Callable, Iterable
from datetime import UTC, datetime
from functools import partial
from typing import Any, Literal, TypeVar

import anyio
import numpy as np
import pyarrow as pa
from fastapi import APIRouter, Query, Request
from fastapi.responses import StreamingResponse
from pydantic import BaseModel

from interpretrt.demonstration import Demonstration
from interpretrt.gateway.auth import ExperimenterDep
from interpretrt.gateway.errors import ERROR_RESPONSES, ApiError
from interpretrt.gateway.path_params import RecordId
from interpretrt.gateway.spreadsheet_cells import cell
from interpretrt.gateway.state import GatewayState, get_state
from interpretrt.store import schemas as store
from interpretrt.store.errors import NotFound

router = APIRouter(prefix="/admin", tags=["experimenter"], responses=ERROR_RESPONSES)

#: Store requests the overview keeps in flight at once.
STORE_CONCURRENCY = 16
ACTIVE_STATES = ("queued", "running")
Stage = Literal["enrolled", "joined", "teaching", "trained", "submitted"]
T = TypeVar("T")


# --- schemas --------------------------------------------------------------------------------


class CurrentJob(BaseModel):
    id: str
    kind: store.JobKind
    state: store.JobState
    stage: str | None
    progress: float


class ParticipantOverview(BaseModel):
    id: int
    label: str | None
    join_code: str
    condition: store.Condition
    #: Whether the join code has been redeemed.
    joined: bool
    #: enrolled (code not used yet) → joined → teaching (has instructions or demonstrations)
    #: → trained (at least one train-and-test or test) → submitted.
    stage: Stage
    demonstrations_used: int
    demonstrations_total: int
    #: Steps in the used demonstrations, and in all of them.
    demonstration_steps_used: int
    demonstration_steps_total: int
    #: None for the baseline condition, which has no instructions.
    instructions_used: int | None
    instructions_total: int | None
    tests_done: int
    min_tests: int
    #: Nominal expected average speed of the newest train-and-test, if any.
    last_nominal_eas: float | None
    last_activity_at: datetime | None
    current_job: CurrentJob | None
    submitted_policy_id: int | None


class StudyOverview(BaseModel):
    study_id: int
    name: str
    min_tests: int
    generated_at: datetime
    participants: list[ParticipantOverview]


class QueuedJob(BaseModel):
    id: str
    kind: store.JobKind
    state: store.JobState
    participant_id: int | None
    parent_id: str | None
    stage: str | None
    progress: float
    attempts: int
    worker: str | None
    error: str | None
    created_at: datetime
    started_at: datetime | None
    finished_at: datetime | None
    #: Seconds from queued to started (or to now, while queued).
    wait_seconds: float
    #: Seconds from started to finished (or to now, while running); None before it starts.
    run_seconds: float | None


# --- helpers --------------------------------------------------------------------------------


def _missing_study(study_id: int) -> ApiError:
    return ApiError(404, "not_found", f"there is no study with id {study_id}",
                    {"kind": "study", "id": study_id})


async def _study_and_participants(state: GatewayState,
                                  study_id: int) -> tuple[store.Study, list[store.Participant]]:
    try:
        return await asyncio.gather(state.store.get_study(study_id),
                                    state.store.list_participants(study_id))
    except NotFound:
        raise _missing_study(study_id) from None


async def _gather_capped(calls: Iterable[Callable[[], Awaitable[T]]]) -> list[T]:
    gate = asyncio.Semaphore(STORE_CONCURRENCY)

    async def one(call: Callable[[], Awaitable[T]]) -> T:
        async with gate:
            return await call()

    return list(await asyncio.gather(*(one(call) for call in calls)))


def _seconds(start: datetime | None, end: datetime | None, now: datetime) -> float | None:
    if start is None:
        return None
    return max(0.0, ((end or now) - start).total_seconds())


# --- the overview ---------------------------------------------------------------------------


async def _participant_rows(state: GatewayState, participant: store.Participant) -> tuple[
        list[store.Instruction], list[store.Demonstration], list[store.HistoryEntry],
        list[store.Job]]:
    pid = participant.id

    async def no_instructions() -> list[store.Instruction]:
        return []

    instructions = (state.store.list_instructions(pid) if participant.condition == "interpret"
                    else no_instructions())
    return await asyncio.gather(instructions, state.store.list_demonstrations(pid),
                                state.store.history(pid),
                                state.store.list_jobs(participant_id=pid, limit=20))


def _current_job(jobs: list[store.Job]) -> CurrentJob | None:
    active = [job for job in jobs if job.state in ACTIVE_STATES]
    # The parent (a train-and-test chain) says more than the step it is running.
    chosen = next((job for job in active if job.parent_id is None), active[0] if active else None)
    if chosen is None:
        return None
    return CurrentJob(id=chosen.id, kind=chosen.kind, state=chosen.state, stage=chosen.stage,
                      progress=chosen.progress)


def _stage(participant: store.Participant, taught: bool, trained: bool) -> Stage:
    if participant.submitted_policy_id is not None:
        return "submitted"
    if participant.joined_at is None:
        return "enrolled"
    if trained:
        return "trained"
    return "teaching" if taught else "joined"


def _overview(participant: store.Participant, study: store.Study,
              rows: tuple[list[store.Instruction], list[store.Demonstration],
                          list[store.HistoryEntry], list[store.Job]]) -> ParticipantOverview:
    instructions, demonstrations, history, jobs = rows
    used = [d for d in demonstrations if d.used]
    times = [participant.joined_at, participant.submitted_at,
             *(i.updated_at for i in instructions), *(d.updated_at for d in demonstrations),
             *(h.created_at for h in history),
             *(j.finished_at or j.started_at or j.created_at for j in jobs)]
    interpret = participant.condition == "interpret"
    return ParticipantOverview(
        id=participant.id, label=participant.label, join_code=participant.join_code,
        condition=participant.condition,
        joined=participant.joined_at is not None,
        stage=_stage(participant, bool(instructions or demonstrations),
                     bool(history) or participant.tested_count > 0),
        demonstrations_used=len(used), demonstrations_total=len(demonstrations),
        demonstration_steps_used=sum(d.length for d in used),
        demonstration_steps_total=sum(d.length for d in demonstrations),
        instructions_used=sum(i.used for i in instructions) if interpret else None,
        instructions_total=len(instructions) if interpret else None,
        tests_done=participant.tested_count, min_tests=study.min_tests,
        last_nominal_eas=history[-1].nominal_eas if history else None,
        last_activity_at=max((t for t in times if t is not None), default=None),
        current_job=_current_job(jobs), submitted_policy_id=participant.submitted_policy_id)


@router.get("/studies/{study_id}/overview", response_model=StudyOverview)
async def study_overview(study_id: RecordId, request: Request, _: ExperimenterDep) -> StudyOverview:
    """Every participant's live state: stage, counts, tests, last nominal EAS, current job."""
    state = get_state(request)
    study, participants = await _study_and_participants(state, study_id)
    rows = await _gather_capped(partial(_participant_rows, state, p) for p in participants)
    return StudyOverview(study_id=study.id, name=study.name, min_tests=study.min_tests,
                         generated_at=datetime.now(UTC),
                         participants=[_overview(p, study, r) for p, r in zip(participants, rows,
                                                                                strict=True)])


# --- the job queue --------------------------------------------------------------------------


def _queued_job(job: store.Job, now: datetime) -> QueuedJob:
    return QueuedJob(
        id=job.id, kind=job.kind, state=job.state, participant_id=job.participant_id,
        parent_id=job.parent_id, stage=job.stage, progress=job.progress, attempts=job.attempts,
        worker=job.worker, error=job.error, created_at=job.created_at,
        started_at=job.started_at, finished_at=job.finished_at,
        wait_seconds=_seconds(job.queued_at, job.started_at, now) or 0.0,
        run_seconds=_seconds(job.started_at, job.finished_at, now))


@router.get("/jobs", response_model=list[QueuedJob])
async def job_queue(request: Request, _: ExperimenterDep,
                    state: store.JobState | None = None, kind: store.JobKind | None = None,
                    limit: int = Query(100, ge=1, le=1000)) -> list[QueuedJob]:
    """The job queue, newest first, optionally only one state or kind."""
    jobs = await get_state(request).store.list_jobs(state=state, kind=kind, limit=limit)
    now = datetime.now(UTC)
    return [_queued_job(job, now) for job in jobs]


# --- CSV tables -----------------------------------------------------------------------------


Table = Literal["participants", "instructions", "demonstrations", "history"]
COLUMNS: dict[str, list[str]] = {
    "participants": ["study_id", "study_name", "id", "label", "join_code", "condition",
                     "enrolment_index", "tested_count", "submitted_policy_id", "submitted_at",
                     "joined_at", "created_at"],
    "instructions": ["study_id", "participant_id", "condition", "id", "position",
                     "used", "text", "created_at", "updated_at"],
    "demonstrations": ["study_id", "participant_id", "condition", "id",
                       "track_seed", "start", "length", "source", "used", "metrics",
                       "npz_bytes", "created_at", "updated_at"],
    "history": ["study_id", "participant_id", "condition", "id", "policy_id",
                "nominal_eas", "rollout_id", "created_at"],
}


def _csv_line(values: Iterable[Any]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow([cell(v) for v in values])
    return buffer.getvalue()


async def _table_rows(state: GatewayState, table: str, study: store.Study,
                      p: store.Participant) -> list[list[Any]]:
    head = [study.id, p.id, p.condition]
    if table == "participants":
        return [[study.id, study.name, p.id, p.label, p.join_code, p.condition, p.enrolment_index,
                 p.tested_count, p.submitted_policy_id, p.submitted_at, p.joined_at,
                 p.created_at]]
    if table == "instructions":
        if p.condition != "interpret":
            return []
        return [[*head, i.id, i.position, i.used, i.text, i.created_at, i.updated_at]
                for i in await state.store.list_instructions(p.id)]
    if table == "demonstrations":
        return [[*head, d.id, d.track_seed, d.start, d.length, d.source, d.used, d.metrics,
                 d.npz_bytes, d.created_at, d.updated_at]
                for d in await state.store.list_demonstrations(p.id)]
    return [[*head, h.id, h.policy_id, h.nominal_eas, h.rollout_id, h.created_at]
            for h in await state.store.history(p.id)]


async def _csv_stream(state: GatewayState, table: str, study: store.Study,
                      participants: list[store.Participant]) -> AsyncIterator[bytes]:
    yield _csv_line(COLUMNS[table]).encode()
    for participant in participants:
        rows = await _table_rows(state, table, study, participant)
        yield "".join(_csv_line(row) for row in rows).encode()


@router.get("/studies/{study_id}/export/{table}.csv",
            responses={200: {"content": {"text/csv": {}}}})
async def export_table(study_id: RecordId, table: Table, request: Request,
                       _: ExperimenterDep) -> StreamingResponse:
    """One table of the study as CSV (header row, then one row per record, by participant)."""
    state = get_state(request)
    study, participants = await _study_and_participants(state, study_id)
    name = f"study-{study_id}-{table}.csv"
    return StreamingResponse(_csv_stream(state, table, study, participants),
                             media_type="text/csv; charset=utf-8",
                             headers={"Content-Disposition": f'attachment; filename="{name}"'})


# --- the demonstrations as a Minari dataset ---------------------------------------------------

MINARI_FORMAT = "arrow"
#: The Minari release whose layout this writes (Minari refuses datasets of unknown versions).
MINARI_VERSION = "0.5.3"


def dataset_id(study_id: int) -> str:
    return f"interpretrt/study-{study_id}-v0"


def _box(shape: list[int], low: float | list[float], high: float | list[float]) -> dict[str, Any]:
    size = int(np.prod(shape))
    lows = low if isinstance(low, list) else [low] * size
    highs = high if isinstance(high, list) else [high] * size
    return {"type": "Box", "dtype": "float32", "shape": shape,
            "low": np.reshape(lows, shape).tolist(), "high": np.reshape(highs, shape).tolist()}


#: Spaces in Minari's JSON serialisation (`minari.serialization.serialize_space`).
OBSERVATION_SPACE = {"type": "Dict", "subspaces": {
    "tiles": _box([8, 7], -1.0, 1.0), "indicators": _box([7], -1.0, 1.0)}}
ACTION_SPACE = _box([3], [-1.0, 0.0, 0.0], [1.0, 1.0, 1.0])


def _fixed(values: np.ndarray) -> pa.FixedSizeListArray:
    flat = values.reshape(values.shape[0], -1)
    return pa.FixedSizeListArray.from_arrays(pa.array(flat.reshape(-1)), flat.shape[1])


def episode_arrow(episode_id: int, demo: Demonstration) -> bytes:
    """One episode as an Arrow IPC file laid out as Minari's arrow storage writes it.

    Minari keeps T + 1 observations (the last is the one after the final action) and pads the
    per-step columns to that length. A demonstration records the T observations an action was
    chosen from, so the final observation repeats the last one; rewards are not recorded (0),
    and the episode ends truncated unless its metrics say it completed or ended early.
    """
    steps = len(demo)

    def padded(values: np.ndarray) -> np.ndarray:
        return np.concatenate([values, values[-1:]], axis=0)

    done = np.zeros(steps + 1, dtype=bool)
    done[steps - 1] = True
    # The environment terminates an episode that completed the lap or left the track for good.
    metrics = demo.metrics or {}
    finished = bool(metrics.get("completed") or metrics.get("ended_early"))
    actions = np.concatenate([demo.actions, np.zeros((1, 3), np.float32)], axis=0)
    batch = pa.RecordBatch.from_pydict({
        "episode_id": pa.array(np.full(steps + 1, episode_id, dtype=np.int32)),
        "observations": pa.StructArray.from_arrays(
            [_fixed(padded(demo.tiles)), _fixed(padded(demo.indicators))],
            names=["tiles", "indicators"]),
        "actions": _fixed(actions),
        "rewards": pa.array(np.zeros(steps + 1, dtype=np.float64)),
        "terminations": pa.array(done & finished),
        "truncations": pa.array(done & (not finished)),
    })
    sink = io.BytesIO()
    with pa.ipc.new_file(sink, batch.schema) as writer:
        writer.write_batch(batch)
    return sink.getvalue()


def _episode_metadata(episode_id: int, record: store.Demonstration,
                      participant: store.Participant) -> dict[str, Any]:
    return {"id": episode_id, "total_steps": record.length, "seed": record.track_seed,
            "options": {"start": record.start},
            "interpretrt": {"demonstration_id": record.id, "participant_id": participant.id,
                            "participant_label": participant.label,
                            "condition": participant.condition, "used": record.used,
                            "source": record.source, "metrics": record.metrics,
                            "created_at": record.created_at.isoformat()}}


def _dataset_metadata(study: store.Study, episodes: int, steps: int) -> dict[str, Any]:
    return {"dataset_id": dataset_id(study.id), "data_format": MINARI_FORMAT,
            "total_episodes": episodes, "total_steps": steps,
            "observation_space": json.dumps(OBSERVATION_SPACE),
            "action_space": json.dumps(ACTION_SPACE),
            "env_spec": None, "eval_env_spec": None, "minari_version": MINARI_VERSION,
            "author": "InterPReT study export", "algorithm_name": "human and teacher driving",
            "description": f"Demonstrations of study {study.id} ({study.name}); per-episode "
                           "metadata.json holds the participant, condition and used flag.",
            "requirements": []}


class _ChunkSink:
    """A write-only file for `zipfile` (it falls back to data descriptors without `tell`)."""

    def __init__(self) -> None:
        self.chunks: list[bytes] = []

    def write(self, data: bytes) -> int:
        self.chunks.append(bytes(data))
        return len(data)

    def flush(self) -> None:
        return None

    def take(self) -> bytes:
        data, self.chunks = b"".join(self.chunks), []
        return data


async def _zip_stream(state: GatewayState, study: store.Study,
                      participants: list[store.Participant],
                      used: bool | None) -> AsyncIterator[bytes]:
    root = f"{dataset_id(study.id)}/data"
    sink = _ChunkSink()
    archive = zipfile.ZipFile(sink, "w", compression=zipfile.ZIP_DEFLATED)  # type: ignore[arg-type]
    episodes = steps = 0
    for participant in participants:
        for record in await state.store.list_demonstrations(participant.id, used=used):
            npz = await state.store.demonstration_npz(record.id)
            episode = episodes

            def write(npz: bytes = npz, episode: int = episode,
                      record: store.Demonstration = record,
                      participant: store.Participant = participant) -> None:
                arrow = episode_arrow(episode, Demonstration.from_npz(npz))
                archive.writestr(f"{root}/{episode}/part-0.arrow", arrow)
                archive.writestr(f"{root}/{episode}/metadata.json",
                                 json.dumps(_episode_metadata(episode, record, participant)))

            await anyio.to_thread.run_sync(write)
            episodes, steps = episodes + 1, steps + record.length
            yield sink.take()
    archive.writestr(f"{root}/metadata.json",
                     json.dumps(_dataset_metadata(study, episodes, steps), indent=1))
    archive.close()
    yield sink.take()


@router.get("/studies/{study_id}/export/demonstrations.zip",
            responses={200: {"content": {"application/zip": {}}}})
async def export_demonstrations(study_id: RecordId, request: Request, _: ExperimenterDep,
                                used: bool | None = None) -> StreamingResponse:
    """The study's demonstrations as a Minari (arrow format) dataset folder, zipped; `used`
    keeps only the used (true) or set-aside (false) ones."""
    state = get_state(request)
    study, participants = await _study_and_participants(state, study_id)
    name = f"study-{study_id}-demonstrations.zip"
    return StreamingResponse(_zip_stream(state, study, participants, used),
                             media_type="application/zip",
                             headers={"Content-Disposition": f'attachment; filename="{name}"'})
