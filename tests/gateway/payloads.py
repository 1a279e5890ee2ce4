"""Demonstration payloads for the tests: valid ones, and each way an upload can be wrong."""

from __future__ import annotations

import io
import json

import numpy as np

from interpretrt.carracing.start import NOMINAL_START
from tests.support.factories import demonstration


def valid_npz(steps: int = 50, seed: int = 0) -> bytes:
    return demonstration(steps, seed=seed).to_npz()


def _npz(tiles: np.ndarray, indicators: np.ndarray, actions: np.ndarray) -> bytes:
    metadata = {"format": "interpretrt.demonstration", "version": 1, "track_seed": 0,
                "start": NOMINAL_START.to_dict(), "source": "teacher:test", "metrics": None}
    buffer = io.BytesIO()
    np.savez_compressed(buffer, tiles=tiles, indicators=indicators, actions=actions,
                        metadata=np.array(json.dumps(metadata)))
    return buffer.getvalue()


def misshaped_npz(steps: int = 20) -> bytes:
    """Tiles with 6 features per tile instead of 7."""
    return _npz(np.zeros((steps, 8, 6), np.float32), np.zeros((steps, 7), np.float32),
                np.zeros((steps, 3), np.float32))


def nan_npz(steps: int = 20) -> bytes:
    """An otherwise valid demonstration with one NaN in its indicators."""
    indicators = np.zeros((steps, 7), np.float32)
    indicators[3, 1] = np.nan
    return _npz(np.zeros((steps, 8, 7), np.float32), indicators, np.zeros((steps, 3), np.float32))


def incompressible(size: int) -> bytes:
    """`size` random bytes: no compression shrinks them below the body limit."""
    return np.random.default_rng(1).integers(0, 256, size, dtype=np.uint8).tobytes()
