"""The study's demonstrations as a Minari dataset (its `arrow` data format), zipped as it streams.

The folder layout, the spaces in Minari's JSON form and the per-episode Arrow files are what
Minari's own arrow storage writes, so `minari.load_dataset` reads the unzipped export. The zip
goes out one demonstration at a time: memory holds one demonstration's arrays, never the study's.
"""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import AsyncIterator
from typing import Any

import anyio
import numpy as np
import pyarrow as pa

from interpretrt.demonstration import Demonstration
from interpretrt.gateway.state import GatewayState
from interpretrt.gateway.stream_sink import ChunkSink
from interpretrt.store import schemas as store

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
                            "discarded": record.discarded,
                            "interrupted": record.interrupted, "note": record.note,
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


async def dataset_zip_stream(state: GatewayState, study: store.Study,
                             participants: list[store.Participant],
                             used: bool | None) -> AsyncIterator[bytes]:
    """The zip's bytes, one demonstration at a time; `used` keeps one box (None: all)."""
    root = f"{dataset_id(study.id)}/data"
    sink = ChunkSink()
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
