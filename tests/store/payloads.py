"""Payloads for the store's tests: demonstration npz (valid and broken), safetensors weights,
PNG thumbnails. Built from the real formats, never from canned bytes."""

from __future__ import annotations

import io
import json
import struct
import zlib

import numpy as np
from safetensors.numpy import save

from interpretrt.carracing.start import StartConfig
from interpretrt.demonstration import FORMAT_NAME, FORMAT_VERSION, Demonstration


def demonstration(steps: int = 40, track_seed: int = 7, source: str = "human",
                  speed: float = 40.0) -> Demonstration:
    rng = np.random.default_rng(track_seed + steps)
    actions = np.stack([rng.uniform(-1, 1, steps), rng.uniform(0, 1, steps),
                        np.zeros(steps)], axis=1)
    return Demonstration(track_seed=track_seed, start=StartConfig(tile=3, speed=speed),
                         tiles=rng.uniform(-1, 1, (steps, 8, 7)),
                         indicators=rng.uniform(-1, 1, (steps, 7)), actions=actions,
                         source=source)


def raw_npz(tiles: np.ndarray, indicators: np.ndarray, actions: np.ndarray) -> bytes:
    """An npz in the wire layout that skips `Demonstration`'s checks (to send broken arrays)."""
    metadata = {"format": FORMAT_NAME, "version": FORMAT_VERSION, "track_seed": 1,
                "start": StartConfig().to_dict(), "source": "human", "metrics": None}
    buffer = io.BytesIO()
    np.savez(buffer, tiles=tiles.astype(np.float32), indicators=indicators.astype(np.float32),
             actions=actions.astype(np.float32), metadata=np.array(json.dumps(metadata)))
    return buffer.getvalue()


def nan_demonstration_npz(steps: int = 10) -> bytes:
    actions = np.zeros((steps, 3))
    actions[4, 0] = np.nan
    return raw_npz(np.zeros((steps, 8, 7)), np.zeros((steps, 7)), actions)


def misshaped_demonstration_npz(steps: int = 10) -> bytes:
    return raw_npz(np.zeros((steps, 8, 6)), np.zeros((steps, 7)), np.zeros((steps, 3)))


def weights(kind: str = "mlp", value: float = 0.5) -> bytes:
    tensors = {"layer.weight": np.full((3, 4), value, dtype=np.float32),
               "layer.bias": np.zeros(3, dtype=np.float32)}
    return save(tensors, metadata={"kind": kind})


def png(width: int = 4, height: int = 3) -> bytes:
    """A real (tiny, grey) PNG image."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        body = kind + data
        return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body))

    header = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    pixels = b"".join(b"\x00" + bytes([128] * width) for _ in range(height))
    return (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(pixels))
            + chunk(b"IEND", b""))
