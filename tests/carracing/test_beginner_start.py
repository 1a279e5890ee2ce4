"""The suggested start of a track: chosen from its geometry, the same every time, and with a
straight ahead — checked over many track seeds against a direct reading of the geometry."""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np
import pytest

from interpretrt.carracing.beginner_start import (
    BEGINNER_SPEED,
    MAX_HEADING_DEVIATION,
    beginner_start,
    beginner_start_tile,
    lookahead_tiles,
)
from interpretrt.carracing.env import StructuredCarRacing
from interpretrt.carracing.track import TRACK_DETAIL_STEP_WORLD, TrackGeometry

#: Tracks checked: every seed a study might plausibly use as its track, and then some.
SEEDS = range(200)
#: What a beginner must get at the least: 3 s of straight road at speed 40.
THREE_SECONDS = math.ceil(3 * 40 / TRACK_DETAIL_STEP_WORLD)


@pytest.fixture(scope="module")
def geometries() -> Iterator[dict[int, TrackGeometry]]:
    env = StructuredCarRacing()
    try:
        tracks = {}
        for seed in SEEDS:
            env.reset(seed=seed)
            assert env.geometry is not None
            tracks[seed] = env.geometry
        yield tracks
    finally:
        env.close()


def straight_tiles_ahead(geometry: TrackGeometry, tile: int, limit: int) -> int:
    """Tiles from `tile` on (itself included) before the road turns 20 degrees away from its
    heading or reaches a kerb, read tile by tile."""
    n = geometry.n_tiles
    for k in range(limit):
        i = (tile + k) % n
        turn = math.remainder(float(geometry.headings[i] - geometry.headings[tile]), 2 * math.pi)
        if abs(turn) > MAX_HEADING_DEVIATION or geometry.border[i]:
            return k
    return limit


def test_three_seconds_is_35_tiles_and_the_target_four_seconds_46() -> None:
    assert THREE_SECONDS == lookahead_tiles(3.0) == 35
    assert lookahead_tiles() == 46 and BEGINNER_SPEED == 40.0


def test_every_track_gets_a_straight_ahead_of_its_suggested_start(
        geometries: dict[int, TrackGeometry]) -> None:
    short = {seed: straight_tiles_ahead(g, beginner_start_tile(g), THREE_SECONDS)
             for seed, g in geometries.items()}
    assert all(run == THREE_SECONDS for run in short.values()), \
        {seed: run for seed, run in short.items() if run < THREE_SECONDS}


def test_the_suggested_tile_is_the_first_with_four_seconds_of_straight(
        geometries: dict[int, TrackGeometry]) -> None:
    wanted = lookahead_tiles()
    fallbacks = 0
    for seed, geometry in geometries.items():
        runs = [straight_tiles_ahead(geometry, i, wanted) for i in range(geometry.n_tiles)]
        qualifying = [i for i, run in enumerate(runs) if run >= wanted]
        expected = qualifying[0] if qualifying else int(np.argmax(runs))
        fallbacks += not qualifying
        assert beginner_start_tile(geometry) == expected, seed
    # Most tracks have the full 4 s somewhere; the rest fall back to their longest straight.
    assert fallbacks < len(geometries) // 4


def test_without_a_long_enough_straight_the_longest_one_is_chosen(
        geometries: dict[int, TrackGeometry]) -> None:
    geometry = geometries[3]
    runs = [straight_tiles_ahead(geometry, i, geometry.n_tiles)
            for i in range(geometry.n_tiles)]
    assert max(runs) < 150  # no track is that straight: the fallback must apply
    assert beginner_start_tile(geometry, wanted=150) == int(np.argmax(runs))


def test_tile_zero_is_often_a_bad_place_to_begin(geometries: dict[int, TrackGeometry]) -> None:
    bends_at_zero = sum(straight_tiles_ahead(g, 0, THREE_SECONDS) < THREE_SECONDS
                        for g in geometries.values())
    assert bends_at_zero > len(geometries) // 2  # why the suggested start exists


def test_the_same_track_always_gets_the_same_start() -> None:
    starts = []
    for _ in range(2):
        env = StructuredCarRacing()
        try:
            env.reset(seed=11)
            env.reset(seed=7)  # another track in between changes nothing
            assert env.geometry is not None
            starts.append(beginner_start(env.geometry))
        finally:
            env.close()
    assert starts[0] == starts[1]
    start = starts[0]
    assert (start.lateral_offset, start.heading_offset, start.speed) == (0.0, 0.0, 40.0)


def test_the_simulator_sends_it_with_the_track(geometries: dict[int, TrackGeometry]) -> None:
    from interpretrt.simulator.tracks import track_geometry_of

    for seed in (0, 3, 42):
        track = track_geometry_of(seed)
        assert track["default_start"] == beginner_start(geometries[seed]).to_dict()
        # and the car can be placed there: the env accepts it as a start
        env = StructuredCarRacing()
        try:
            _, info = env.reset(seed=seed, options=track["default_start"])
        finally:
            env.close()
        assert info["start_tile"] == track["default_start"]["tile"]
