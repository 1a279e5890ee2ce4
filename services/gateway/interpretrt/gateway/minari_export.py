"""The study's demonstrations as a Minari dataset (its `arrow` data format), zipped as it streams.

The folder layout, the spaces in Minari's JSON form and the per-episode Arrow files are what
Minari's own arrow storage writes, so `minari.load_dataset` reads the unzipped export, and the
dataset is one Minari can act on: its `env_spec` is our registered environment
(`recover_environment()` makes it), each episode's `seed` and `options` are what its `reset`
takes to start where the demonstration started, and the rewards and the final observation are
the environment's own, from replaying the recorded actions (`demonstration_replay`). The zip goes
out one demonstration at a time: memory holds one demonstration's arrays, never the study's.
"""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import AsyncIterator
from contextlib import suppress
from importlib.metadata import PackageNotFoundError, version
from typing import Any

import anyio
import numpy as np
import pyarrow as pa

from interpretrt.carracing import ENV_ID
from interpretrt.carracing.spaces import (
    ACTION_HIGH,
    ACTION_LOW,
    N_ACTIONS,
    N_INDICATORS,
    N_TILE_FEATURES,
    N_TILES_AHEAD,
    OBSERVATION_HIGH,
    OBSERVATION_LOW,
)
from interpretrt.demonstration import Demonstration
from interpretrt.gateway.demonstration_replay import Replay, replay
from interpretrt.gateway.state import GatewayState
from interpretrt.gateway.stream_sink import ChunkSink
from interpretrt.store_api import schemas as store

MINARI_FORMAT = "arrow"
#: The Minari release whose layout this writes (Minari refuses datasets of unknown versions).
MINARI_VERSION = "0.5.3"
#: The distribution that holds the environment (pyproject's name).
DISTRIBUTION = "interpret-rt"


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
    "tiles": _box([N_TILES_AHEAD, N_TILE_FEATURES], OBSERVATION_LOW, OBSERVATION_HIGH),
    "indicators": _box([N_INDICATORS], OBSERVATION_LOW, OBSERVATION_HIGH)}}
ACTION_SPACE = _box([N_ACTIONS], ACTION_LOW.tolist(), ACTION_HIGH.tolist())


def env_spec_json() -> str:
    """Our environment's registered Gymnasium spec (id, entry point, the 1000-step
    `max_episode_steps`) as `EnvSpec.to_json` writes it, which Minari reads back."""
    import gymnasium

    return gymnasium.spec(ENV_ID).to_json()


def requirements() -> list[str]:
    """What `recover_environment` needs, pinned to the versions that wrote the export: the
    replay is bit-exact only with the same physics."""
    import gymnasium

    pins = [f"gymnasium=={gymnasium.__version__}"]
    with suppress(PackageNotFoundError):  # a checkout that was never installed has no pin
        pins.insert(0, f"{DISTRIBUTION}=={version(DISTRIBUTION)}")
    return pins


def _fixed(values: np.ndarray) -> pa.FixedSizeListArray:
    flat = values.reshape(values.shape[0], -1)
    return pa.FixedSizeListArray.from_arrays(pa.array(flat.reshape(-1)), flat.shape[1])


def episode_arrow(episode_id: int, demo: Demonstration, replay: Replay) -> bytes:
    """One episode as an Arrow IPC file laid out as Minari's arrow storage writes it.

    Minari keeps T + 1 observations (the last is the one after the final action) and pads the
    per-step columns to that length. The T observations an action was chosen from are the
    recorded ones; the last, the rewards and the end come from `replay`. The episode ends
    terminated when the environment terminated it on the last action, truncated otherwise
    (the 1000-step cutoff, or the driver stopped).
    """
    steps = len(demo)
    tiles = np.concatenate([demo.tiles, replay.final_tiles[None]], axis=0)
    indicators = np.concatenate([demo.indicators, replay.final_indicators[None]], axis=0)
    last = np.zeros(steps + 1, dtype=bool)
    last[steps - 1] = True
    actions = np.concatenate([demo.actions, np.zeros((1, 3), np.float32)], axis=0)
    batch = pa.RecordBatch.from_pydict({
        "episode_id": pa.array(np.full(steps + 1, episode_id, dtype=np.int32)),
        "observations": pa.StructArray.from_arrays([_fixed(tiles), _fixed(indicators)],
                                                   names=["tiles", "indicators"]),
        "actions": _fixed(actions),
        "rewards": pa.array(np.concatenate([replay.rewards, [0.0]])),
        "terminations": pa.array(last & replay.terminated),
        "truncations": pa.array(last & (not replay.terminated)),
    })
    sink = io.BytesIO()
    with pa.ipc.new_file(sink, batch.schema) as writer:
        writer.write_batch(batch)
    return sink.getvalue()


def _episode_metadata(episode_id: int, demo: Demonstration, replay: Replay,
                      record: store.Demonstration,
                      participant: store.Participant) -> dict[str, Any]:
    # `options` is exactly what the env's reset takes (a StartConfig dict), so
    # `env.reset(seed=seed, options=options)` starts where the demonstration started.
    return {"id": episode_id, "total_steps": len(demo), "seed": demo.track_seed,
            "options": demo.start.to_dict(),
            "interpretrt": {"demonstration_id": record.id, "participant_id": participant.id,
                            "participant_label": participant.label,
                            "condition": participant.condition, "used": record.used,
                            "discarded": record.discarded,
                            "interrupted": record.interrupted, "note": record.note,
                            "source": record.source, "metrics": record.metrics,
                            "created_at": record.created_at.isoformat(),
                            "replay": replay.summary()}}


def _dataset_metadata(study: store.Study, episodes: int, steps: int) -> dict[str, Any]:
    return {"dataset_id": dataset_id(study.id), "data_format": MINARI_FORMAT,
            "total_episodes": episodes, "total_steps": steps,
            "observation_space": json.dumps(OBSERVATION_SPACE),
            "action_space": json.dumps(ACTION_SPACE),
            "env_spec": env_spec_json(), "eval_env_spec": None,
            "minari_version": MINARI_VERSION,
            "author": "InterPReT study export", "algorithm_name": "human and teacher driving",
            "description": f"Demonstrations of study {study.id} ({study.name}); per-episode "
                           "metadata.json holds the participant, condition and used flag, "
                           "and whether replaying the actions reproduced the recording.",
            "requirements": requirements()}


def write_episode(archive: zipfile.ZipFile, root: str, episode: int, npz: bytes,
                  record: store.Demonstration, participant: store.Participant) -> int:
    """Replay one demonstration and write its two files; returns its step count."""
    demo = Demonstration.from_npz(npz)
    replayed = replay(demo)
    archive.writestr(f"{root}/{episode}/part-0.arrow", episode_arrow(episode, demo, replayed))
    archive.writestr(f"{root}/{episode}/metadata.json",
                     json.dumps(_episode_metadata(episode, demo, replayed, record,
                                                  participant)))
    return len(demo)


async def dataset_zip_stream(state: GatewayState, study: store.Study,
                             participants: list[store.Participant],
                             used: bool | None) -> AsyncIterator[bytes]:
    """The zip's bytes, one demonstration at a time; `used` keeps one box (None: all)."""
    root = f"{dataset_id(study.id)}/data"
    sink = ChunkSink()
    archive = zipfile.ZipFile(sink, "w", compression=zipfile.ZIP_DEFLATED)
    episodes = steps = 0
    for participant in participants:
        for record in await state.store.list_demonstrations(participant.id, used=used):
            npz = await state.store.demonstration_npz(record.id)
            # The replay is CPU work (Box2D): a worker thread, so the event loop goes on.
            steps += await anyio.to_thread.run_sync(write_episode, archive, root, episodes,
                                                    npz, record, participant)
            episodes += 1
            yield sink.take()
    metadata = _dataset_metadata(study, episodes, steps)
    archive.writestr(f"{root}/metadata.json", json.dumps(metadata, indent=1))
    archive.close()
    yield sink.take()
