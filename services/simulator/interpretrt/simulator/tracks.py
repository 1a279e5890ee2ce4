"""Track geometry as JSON: what a browser needs to draw a track, built once per seed and cached.

Besides the shapes it carries `default_start`: the start the driving pages suggest on this track
(`interpretrt.carracing.beginner_start`: the first tile with a straight ahead, not tile 0, which
on most tracks has a sharp corner within 3 s).
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Any

import numpy as np

from interpretrt.carracing.beginner_start import beginner_start
from interpretrt.carracing.rollout import EpisodeSlot

_CACHE_SIZE = 64
_cache: OrderedDict[int, dict[str, Any]] = OrderedDict()
_lock = threading.Lock()


def track_geometry_of(track_seed: int) -> dict[str, Any]:
    """The geometry of the track `track_seed` (tile polygons, centre line, borders, bounds) and
    its suggested `default_start` (a StartConfig dict)."""
    with _lock:
        if track_seed in _cache:
            _cache.move_to_end(track_seed)
            return _cache[track_seed]
    slot = EpisodeSlot()
    try:
        slot.begin(track_seed)
        geometry = jsonable(slot.unwrapped.track_geometry())
        geometry["default_start"] = beginner_start(slot.unwrapped.geometry).to_dict()
    finally:
        slot.close()
    geometry["track_seed"] = track_seed
    with _lock:
        _cache[track_seed] = geometry
        while len(_cache) > _CACHE_SIZE:
            _cache.popitem(last=False)
    return geometry


def jsonable(value: Any) -> Any:
    """Nested numpy arrays and scalars as lists and Python numbers, floats rounded to 4 digits."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        if value.dtype.kind == "f":
            return np.round(value.astype(np.float64), 4).tolist()
        return value.tolist()
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return round(value, 4)
    return value
