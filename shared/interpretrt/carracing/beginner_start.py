"""The suggested start for a person driving a track: the first tile with a straight ahead.

CarRacing's tile 0 is wherever the generator closed the loop: on most tracks a sharp corner comes
within the first 3 s (866 of seeds 0-999 have a kerb within 35 tiles of it), which is no place
for someone's first drive. The suggested start is chosen from the track's geometry alone, so it is
the same every time for one track seed:

- a tile's *clear run* is how many tiles, starting with itself, the road stays within
  `MAX_HEADING_DEVIATION` of that tile's heading with no sharp-corner kerb (`border`);
- the suggested tile is the first one, counting from the start line, whose clear run covers
  `LOOKAHEAD_S` seconds at `BEGINNER_SPEED`; on a track with no such stretch, the tile with the
  longest clear run (the first of them).

On 999 of seeds 0-999 the clear run ahead of the suggested tile covers at least 3 s at speed 40
(seed 540: 2.8 s; tests/carracing/test_beginner_start.py checks seeds 0-199). The paper's
nominal start (tile 0) is unchanged: it is what the evaluation uses. This module imports numpy
only.
"""

from __future__ import annotations

import math

import numpy as np

from interpretrt.carracing.start import StartConfig
from interpretrt.carracing.track import TRACK_DETAIL_STEP_WORLD, TrackGeometry, wrap_angle

#: The speed a suggested start rolls at, and the speed its look-ahead is measured at (the speed
#: readout's scale: world units per second). The paper's nominal start speed.
BEGINNER_SPEED = 40.0
#: Seconds of road ahead, at BEGINNER_SPEED, that should be straight.
LOOKAHEAD_S = 4.0
#: How far the road may turn away from the start tile's heading and still count as straight
#: (radians, 20 degrees: a gentle bend a beginner follows without braking).
MAX_HEADING_DEVIATION = math.radians(20)


def lookahead_tiles(seconds: float = LOOKAHEAD_S, speed: float = BEGINNER_SPEED) -> int:
    """Tiles covered in `seconds` at `speed` (tile centres are TRACK_DETAIL_STEP_WORLD apart)."""
    return math.ceil(seconds * speed / TRACK_DETAIL_STEP_WORLD)


def clear_runs(geometry: TrackGeometry, horizon: int) -> np.ndarray:
    """(n,) for each tile, the tiles of straight road ahead of it, itself included, up to
    `horizon` (a run reaching the horizon reads `horizon`)."""
    n = geometry.n_tiles
    horizon = min(horizon, n)
    ahead = (np.arange(n)[:, None] + np.arange(horizon)[None, :]) % n
    turned = np.abs(wrap_angle(geometry.headings[ahead] - geometry.headings[:, None]))
    blocked = (turned > MAX_HEADING_DEVIATION) | geometry.border[ahead]
    return np.where(blocked.any(axis=1), blocked.argmax(axis=1), horizon)


def beginner_start_tile(geometry: TrackGeometry, wanted: int | None = None) -> int:
    """The suggested start tile of a track (see the module's docstring); `wanted` is the clear
    run asked for, in tiles (default: LOOKAHEAD_S at BEGINNER_SPEED)."""
    wanted = lookahead_tiles() if wanted is None else wanted
    runs = clear_runs(geometry, wanted)
    long_enough = np.flatnonzero(runs >= wanted)
    return int(long_enough[0]) if long_enough.size else int(np.argmax(runs))


def beginner_start(geometry: TrackGeometry) -> StartConfig:
    """The suggested start: that tile, centred, facing the road, rolling at BEGINNER_SPEED."""
    return StartConfig(tile=beginner_start_tile(geometry), lateral_offset=0.0,
                       heading_offset=0.0, speed=BEGINNER_SPEED)
