"""Track geometry rebuilt from CarRacing's generated track.

Holds `TrackGeometry` (tile centres, headings, curvature, border flags, road polygons as numpy
arrays), the world-to-track-unit scale and `border_flags`, which re-derives CarRacing's red-white
corner markers. CarRacing keeps those flags in a local of `_create_track` and never stores them, so
`border_flags` applies the same rule to `env.track`.

Conventions (CarRacing's world, Box2D coordinates, y up):
- ``env.track[i] = (alpha, beta, x, y)``; road tile ``i`` is the quad between track points
  ``i - 1`` and ``i`` (tile 0 joins the last point to the first).
- A tile's centre is the midpoint of its two track points; its heading is the direction from
  point ``i - 1`` to point ``i`` as an ``atan2`` angle (0 = +x, counter-clockwise positive), so
  ``heading = beta + pi / 2`` up to the generator's half-step smoothing.

This module imports numpy only; the geometry is built from the plain track list.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

# CarRacing's constants (gymnasium.envs.box2d.car_racing), repeated so this module needs no Box2D.
SCALE = 6.0
TRACK_WIDTH_WORLD = 40 / SCALE  # CarRacing's TRACK_WIDTH is the road's half-width
TRACK_DETAIL_STEP_WORLD = 21 / SCALE
TRACK_TURN_RATE = 0.31
BORDER_MIN_COUNT = 4
PLAYFIELD_WORLD = 2000 / SCALE

#: The observation's length unit: the road is 0.4 track units wide, so its half-width (0.2 track
#: units) is CarRacing's TRACK_WIDTH; one track unit is 33.3 world units.
TRACK_HALF_WIDTH = 0.2
WORLD_PER_TRACK_UNIT = TRACK_WIDTH_WORLD / TRACK_HALF_WIDTH
#: Distance between consecutive tile centres, in track units (the generator's fixed step).
TILE_SPACING = TRACK_DETAIL_STEP_WORLD / WORLD_PER_TRACK_UNIT


def wrap_angle(angle: np.ndarray | float) -> Any:
    """Wrap angles into [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def border_flags(track: Sequence[tuple[float, float, float, float]]) -> np.ndarray:
    """CarRacing's red-white border flags, one bool per tile, by the generator's own rule.

    A tile is a sharp corner when the last BORDER_MIN_COUNT heading steps all turn the same way by
    more than 0.2 * TRACK_TURN_RATE; each such tile also marks the BORDER_MIN_COUNT - 1 tiles
    before it.
    """
    beta = np.array([point[1] for point in track], dtype=np.float64)
    n = len(beta)
    # step[i] = beta[i] - beta[i-1], with CarRacing's negative indices wrapping around
    step = beta - np.roll(beta, 1)
    sharp = np.abs(step) > TRACK_TURN_RATE * 0.2
    side = np.sign(step)
    good = np.ones(n, dtype=bool)
    oneside = np.zeros(n)
    for back in range(BORDER_MIN_COUNT):
        good &= np.roll(sharp, back)
        oneside += np.roll(side, back)
    good &= np.abs(oneside) == BORDER_MIN_COUNT
    # Spread each flag to the tiles before it in CarRacing's order: the in-place loop lets flags
    # near tile 0 that wrapped onto the last tiles spread once more (a vectorised OR would not).
    border = good.tolist()
    for i in range(n):
        for back in range(BORDER_MIN_COUNT):
            border[i - back] |= border[i]
    return np.array(border, dtype=bool)


@dataclass(frozen=True, eq=False)
class TrackGeometry:
    """One generated track as arrays (world units unless the name says track units).

    Attributes:
        points: (n, 2) CarRacing's track points.
        centres: (n, 2) tile centres.
        headings: (n,) tile headings, atan2 convention (0 = +x, counter-clockwise positive).
        tangents: (n, 2) unit vectors along the road; normals: (n, 2) unit vectors to its left.
        curvature: (n,) signed heading change per tile (radians, positive = road turns left),
            the central difference of the headings.
        border: (n,) CarRacing's red-white corner flags.
        polygons: (n, 4, 2) road quads as CarRacing builds them.
    """

    points: np.ndarray
    centres: np.ndarray
    headings: np.ndarray
    tangents: np.ndarray
    normals: np.ndarray
    curvature: np.ndarray
    border: np.ndarray
    polygons: np.ndarray

    @property
    def n_tiles(self) -> int:
        return int(self.centres.shape[0])

    @classmethod
    def from_track(cls, track: Sequence[tuple[float, float, float, float]]) -> TrackGeometry:
        """Build the geometry from CarRacing's ``env.track`` list."""
        raw = np.array(track, dtype=np.float64)
        beta, points = raw[:, 1], raw[:, 2:4]
        previous = np.roll(points, 1, axis=0)
        centres = 0.5 * (points + previous)
        delta = points - previous
        headings = np.arctan2(delta[:, 1], delta[:, 0])
        tangents = np.column_stack([np.cos(headings), np.sin(headings)])
        normals = np.column_stack([-tangents[:, 1], tangents[:, 0]])
        curvature = 0.5 * wrap_angle(np.roll(headings, -1) - np.roll(headings, 1))
        across = np.column_stack([np.cos(beta), np.sin(beta)]) * TRACK_WIDTH_WORLD
        polygons = np.stack(
            [points - across, points + across, previous + np.roll(across, 1, axis=0),
             previous - np.roll(across, 1, axis=0)],
            axis=1,
        )
        return cls(
            points=points,
            centres=centres,
            headings=headings,
            tangents=tangents,
            normals=normals,
            curvature=curvature,
            border=border_flags(track),
            polygons=polygons,
        )

    def nearest_tile(self, position: np.ndarray) -> int:
        """Index of the tile centre nearest to a world position (whole-track search)."""
        offset = self.centres - position
        return int(np.argmin(np.einsum("ij,ij->i", offset, offset)))

    def pose_on_tile(
        self, tile: int, lateral_offset: float = 0.0, heading_offset: float = 0.0
    ) -> tuple[float, float, float]:
        """World ``(x, y, box2d_angle)`` of a car on `tile`'s centre line, shifted and turned.

        `lateral_offset` is in track units (positive = left of centre), `heading_offset` in
        radians (positive = turned left of the road). Box2D's car angle is 0 when the car faces +y,
        hence the quarter turn.
        """
        centre = self.centres[tile] + lateral_offset * WORLD_PER_TRACK_UNIT * self.normals[tile]
        angle = float(self.headings[tile]) - math.pi / 2 + heading_offset
        return float(centre[0]), float(centre[1]), angle

    def to_dict(self) -> dict[str, Any]:
        """A JSON-friendly description for drawing the track (world units)."""
        low = self.polygons.reshape(-1, 2).min(axis=0)
        high = self.polygons.reshape(-1, 2).max(axis=0)
        return {
            "n_tiles": self.n_tiles,
            "units": "world",
            "world_per_track_unit": WORLD_PER_TRACK_UNIT,
            "road_width": 2 * TRACK_WIDTH_WORLD,
            "road_width_track_units": 2 * TRACK_HALF_WIDTH,
            "tile_spacing": TRACK_DETAIL_STEP_WORLD,
            "tiles": np.round(self.polygons, 4).tolist(),
            "centre_line": np.round(self.centres, 4).tolist(),
            "headings": np.round(self.headings, 5).tolist(),
            "curvature": np.round(self.curvature, 5).tolist(),
            "border": [bool(flag) for flag in self.border],
            "bounds": {
                "min_x": float(low[0]),
                "min_y": float(low[1]),
                "max_x": float(high[0]),
                "max_y": float(high[1]),
            },
            "playfield": PLAYFIELD_WORLD,
        }
