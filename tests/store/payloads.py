"""Payloads for the store's tests: demonstration npz (valid and broken), safetensors weights,
PNG thumbnails. Built from the real formats, never from canned bytes."""

from __future__ import annotations

import io
import json
import struct
import zipfile
import zlib

import numpy as np
from safetensors.numpy import save

from interpretrt.carracing.start import StartConfig
from interpretrt.demonstration import FORMAT_NAME, FORMAT_VERSION, Demonstration
from tests.support import factories


def demonstration(steps: int = 40, track_seed: int = 7, source: str = "human",
                  speed: float = 40.0) -> Demonstration:
    """The suite's random demonstration on a track and start of the store tests' own."""
    return factories.demonstration(steps, seed=track_seed + steps, track_seed=track_seed,
                                   start=StartConfig(tile=3, speed=speed), source=source)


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


# --- hostile archives: each is what a fuzzer or an attacker sends, built byte by byte ----------


def _npy(array: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


def _npy_header_only(descr: str, shape: tuple[int, ...]) -> bytes:
    """A `.npy` member whose header declares `shape` of `descr`, followed by 64 bytes only."""
    buffer = io.BytesIO()
    np.lib.format.write_array_header_1_0(buffer, {"descr": descr, "fortran_order": False,
                                                  "shape": shape})
    return buffer.getvalue() + bytes(64)


def archive(metadata_text: str | None = None, **members: bytes) -> bytes:
    """A valid demonstration's npz with some members (`tiles.npy`, `metadata.npy`, ...) swapped
    for raw bytes, or its metadata for raw JSON text."""
    demo = demonstration(12)
    parts = {"tiles.npy": _npy(demo.tiles), "indicators.npy": _npy(demo.indicators),
             "actions.npy": _npy(demo.actions),
             "metadata.npy": _npy(np.array(metadata_text or json.dumps(demo.metadata())))}
    parts.update({f"{name}.npy": data for name, data in members.items()})
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as zipped:
        for name, data in parts.items():
            zipped.writestr(name, data)
    return buffer.getvalue()


def huge_shape_npz() -> bytes:
    """Tiles whose header declares (2**40, 8, 7) floats (9 TB) in a 200-byte member."""
    return archive(tiles=_npy_header_only("<f4", (2**40, 8, 7)))


def huge_string_npz() -> bytes:
    """Metadata whose header declares one string of 50 million characters (200 MB)."""
    return archive(metadata=_npy_header_only("<U50000000", ()))


def metadata_with(**changes: object) -> str:
    """The JSON metadata of a valid demonstration, with `changes` applied."""
    return json.dumps({**demonstration(12).metadata(), **changes})


def deep_metadata_npz(depth: int = 100_000) -> bytes:
    """Metadata JSON nested `depth` levels deep (Python's parser gives up near 1000)."""
    text = metadata_with()[:-1] + ', "deep": ' + "[" * depth + "]" * depth + "}"
    return archive(metadata_text=text)
