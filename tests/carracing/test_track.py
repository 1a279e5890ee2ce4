"""Track geometry rebuilt from CarRacing's track: borders, centres, headings, determinism."""

from __future__ import annotations

import json

import numpy as np
import pytest

from interpretrt.carracing.env import StructuredCarRacing
from interpretrt.carracing.track import (
    TILE_SPACING,
    TRACK_DETAIL_STEP_WORLD,
    TrackGeometry,
    border_flags,
)


def carracing_border_flags(env: StructuredCarRacing) -> list[bool]:
    """What CarRacing drew: each tile's quad is followed by a kerb quad when the tile is a corner
    (kerbs have tuple colours, road tiles numpy colours)."""
    flags: list[bool] = []
    for _, color in env.road_poly:
        if isinstance(color, tuple):
            flags[-1] = True
        else:
            flags.append(False)
    return flags


@pytest.mark.parametrize("seed", [0, 1, 3, 7])
def test_border_flags_match_what_carracing_drew(env: StructuredCarRacing, seed: int) -> None:
    env.reset(seed=seed)
    expected = carracing_border_flags(env)
    assert border_flags(env.track).tolist() == expected
    assert any(expected)


def test_geometry_of_a_known_track(env: StructuredCarRacing) -> None:
    env.reset(seed=3)
    geometry = env.geometry
    assert geometry is not None and geometry.n_tiles == len(env.track)
    # centres are midpoints of equal steps: spaced one step apart, a little less in bends; tile 0
    # closes the loop and is longer (CarRacing glues the ends with a gap of up to one step)
    steps = np.linalg.norm(np.diff(geometry.centres, axis=0), axis=1)[1:]
    assert np.median(steps) == pytest.approx(TRACK_DETAIL_STEP_WORLD, rel=1e-3)
    assert steps.max() <= TRACK_DETAIL_STEP_WORLD * 1.0001
    assert pytest.approx(0.105) == TILE_SPACING
    # headings agree with CarRacing's beta (+ a quarter turn), up to its half-step smoothing
    beta = np.array([point[1] for point in env.track])
    diff = (geometry.headings - (beta + np.pi / 2) + np.pi) % (2 * np.pi) - np.pi
    assert np.abs(diff[1:]).max() < 0.2
    # the tile polygons are exactly the road CarRacing built
    for index in (0, 5, 100):
        quad = np.array(env.road_poly[_poly_index(env, index)][0])
        np.testing.assert_allclose(geometry.polygons[index], quad, atol=1e-9)


def _poly_index(env: StructuredCarRacing, tile: int) -> int:
    seen = -1
    for position, (_, color) in enumerate(env.road_poly):
        if not isinstance(color, tuple):
            seen += 1
            if seen == tile:
                return position
    raise AssertionError(tile)


def test_same_seed_same_track_in_any_order() -> None:
    first, second = StructuredCarRacing(), StructuredCarRacing()
    first.reset(seed=11)
    first.reset(seed=5)
    second.reset(seed=5)
    assert first.track == second.track
    first.reset(seed=11)
    assert first.track != second.track


def test_track_geometry_is_json_friendly(env: StructuredCarRacing) -> None:
    env.reset(seed=3)
    data = json.loads(json.dumps(env.track_geometry()))
    n = data["n_tiles"]
    assert len(data["tiles"]) == n and len(data["centre_line"]) == n and len(data["border"]) == n
    assert data["road_width"] == pytest.approx(40 / 6 * 2)
    assert data["road_width_track_units"] == pytest.approx(0.4)
    bounds = data["bounds"]
    assert bounds["min_x"] < bounds["max_x"] and bounds["min_y"] < bounds["max_y"]
    assert data["start_tile"] == 0


def test_pose_on_tile_offsets_to_the_left(env: StructuredCarRacing) -> None:
    env.reset(seed=3)
    geometry: TrackGeometry = env.geometry  # type: ignore[assignment]
    x0, y0, _ = geometry.pose_on_tile(20)
    x1, y1, _ = geometry.pose_on_tile(20, lateral_offset=0.1)
    left = np.array([x1 - x0, y1 - y0]) / np.hypot(x1 - x0, y1 - y0)
    np.testing.assert_allclose(left, geometry.normals[20])
    tangent = geometry.tangents[20]
    assert tangent[0] * left[1] - tangent[1] * left[0] > 0  # left of the direction of travel
