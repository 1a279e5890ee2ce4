"""The observation: slot table, hand-computed values on a known track, synthetic states."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from interpretrt.carracing.env import StructuredCarRacing
from interpretrt.carracing.observation import (
    INDICATOR_SLOTS,
    N_TILES_AHEAD,
    TILE_SLOTS,
    TILE_SPACING,
    TRACK_HALF_WIDTH,
    slot_table_markdown,
    synthetic_observation,
)
from interpretrt.carracing.start import StartConfig
from tests.carracing.conftest import TRACK_SEED

DOCS_PAGE = Path(__file__).resolve().parents[2] / "docs" / "environment.md"


def test_slot_layout_follows_the_paper() -> None:
    assert [s.index for s in TILE_SLOTS] == list(range(7))
    assert [s.index for s in INDICATOR_SLOTS] == list(range(7))
    tiles = {s.index: s.name for s in TILE_SLOTS}
    assert (tiles[0], tiles[1], tiles[4], tiles[6]) == ("x", "y", "theta", "border")
    indicators = {s.index: s.name for s in INDICATOR_SLOTS}
    assert (indicators[0], indicators[1]) == ("speed", "heading")
    assert N_TILES_AHEAD == 8 and TRACK_HALF_WIDTH == 0.2
    for slot in (*TILE_SLOTS, *INDICATOR_SLOTS):
        assert slot.unit and slot.normalisation and slot.description


def test_docs_page_table_is_generated_from_the_slot_data() -> None:
    page = DOCS_PAGE.read_text()
    begin, end = "<!-- observation-table:begin -->\n", "<!-- observation-table:end -->"
    committed = page.split(begin, 1)[1].split(end, 1)[0]
    assert committed == slot_table_markdown(), (
        "docs/environment.md's table is stale: run "
        "python -c 'import interpretrt.carracing.observation as o; o.update_docs_page()'"
    )


def straight_tile(env: StructuredCarRacing, span: int = 12) -> int:
    """A tile with straight road for `span` tiles from it."""
    curvature = np.abs(env.geometry.curvature)  # type: ignore[union-attr]
    for tile in range(5, len(curvature) - span):
        if curvature[tile : tile + span].max() < 1e-6:
            return tile
    raise AssertionError("no straight piece on this track")


def test_centred_aligned_car_sees_zero_offset_and_heading(env: StructuredCarRacing) -> None:
    env.reset(seed=TRACK_SEED)
    tile = straight_tile(env)
    obs, _ = env.reset(seed=TRACK_SEED, options=StartConfig(tile=tile, speed=0).to_dict())
    tiles = obs["tiles"]
    assert env.progress_state()["tile"] == tile
    np.testing.assert_allclose(tiles[:, 0], 0.0, atol=1e-5)  # x
    np.testing.assert_allclose(tiles[:, 4], 0.0, atol=1e-5)  # theta
    np.testing.assert_allclose(tiles[:, 2], 0.0, atol=1e-5)  # offset
    np.testing.assert_allclose(tiles[:, 1], np.arange(8) * TILE_SPACING, atol=1e-5)  # y
    np.testing.assert_allclose(tiles[:, 5], np.arange(8) * TILE_SPACING, atol=1e-5)
    assert obs["indicators"][0] == pytest.approx(0.0, abs=1e-6)


def test_offset_left_gives_positive_x(env: StructuredCarRacing) -> None:
    env.reset(seed=TRACK_SEED)
    tile = straight_tile(env)
    start = StartConfig(tile=tile, lateral_offset=0.1, speed=40)
    obs, _ = env.reset(seed=TRACK_SEED, options=start.to_dict())
    np.testing.assert_allclose(obs["tiles"][:, 0], 0.1, atol=1e-5)
    np.testing.assert_allclose(obs["tiles"][:, 2], 0.1, atol=1e-5)
    assert obs["indicators"][0] == pytest.approx(0.4, abs=1e-4)
    assert env.readouts()["distance_to_centre"] == pytest.approx(0.1, abs=1e-6)


def test_car_turned_left_sees_the_road_to_its_right(env: StructuredCarRacing) -> None:
    env.reset(seed=TRACK_SEED)
    tile = straight_tile(env)
    start = StartConfig(tile=tile, heading_offset=0.2)
    obs, _ = env.reset(seed=TRACK_SEED, options=start.to_dict())
    tiles = obs["tiles"]
    np.testing.assert_allclose(tiles[:, 4], -0.2 / math.pi, atol=1e-5)  # road points right
    assert (tiles[1:, 0] > 0).all()  # tiles ahead lie to the car's right
    assert env.readouts()["angle"] == pytest.approx(0.2, abs=1e-6)


def test_left_bend_ahead_has_positive_theta(env: StructuredCarRacing) -> None:
    env.reset(seed=TRACK_SEED)
    geometry = env.geometry
    assert geometry is not None
    curvature = geometry.curvature
    # a tile whose next 8 tiles all turn left, starting with straight road
    tile = next(
        t for t in range(1, geometry.n_tiles - 10)
        if (curvature[t + 3 : t + 8] > 0.02).all() and abs(curvature[t]) < 0.02
    )
    obs, _ = env.reset(seed=TRACK_SEED, options=StartConfig(tile=tile).to_dict())
    tiles = obs["tiles"]
    assert (tiles[4:, 4] > 0).all()  # theta: the road turns left
    assert (tiles[4:, 3] > 0).all()  # curvature positive
    assert (tiles[5:, 0] < 0).all()  # the tiles bend away to the car's left
    assert np.all(np.diff(tiles[3:, 4]) > 0)


def test_observation_is_float32_and_inside_the_box(env: StructuredCarRacing) -> None:
    obs, _ = env.reset(seed=TRACK_SEED, options=StartConfig(speed=120).to_dict())
    for _ in range(60):  # full gas, no steering: off the road and far from it
        obs, *_ = env.step(np.array([0.3, 1.0, 0.0], dtype=np.float32))
        assert env.observation_space.contains(obs)
    assert obs["indicators"][5] == 1.0  # all wheels on grass


def test_synthetic_matches_a_real_observation_on_a_straight(env: StructuredCarRacing) -> None:
    env.reset(seed=TRACK_SEED)
    tile = straight_tile(env)
    start = StartConfig(tile=tile, lateral_offset=0.07, heading_offset=-0.1, speed=50)
    real_tiles, real_ind = env.reset(seed=TRACK_SEED, options=start.to_dict())[0].values()
    tiles, indicators = synthetic_observation(
        offset=0.07, heading=-0.1, speed=50, absolute_heading=env.car.hull.angle
    )
    np.testing.assert_allclose(tiles, real_tiles, atol=2e-3)
    np.testing.assert_allclose(indicators, real_ind, atol=2e-3)


def test_synthetic_conventions() -> None:
    tiles, indicators = synthetic_observation(offset=0.1)
    np.testing.assert_allclose(tiles[:, 0], 0.1, atol=1e-6)
    tiles, _ = synthetic_observation(curvature=0.1)
    assert (tiles[1:, 4] > 0).all() and (tiles[2:, 0] < 0).all()
    assert (tiles[:, 6] == 1).all()  # 0.1 rad per tile is a sharp corner by CarRacing's rule
    tiles, _ = synthetic_observation(curvature=0.1, border=0.0)
    assert (tiles[:, 6] == 0).all()
    tiles, indicators = synthetic_observation(offset=0.5, speed=250)
    assert indicators[0] == 1.0 and indicators[5] == 1.0 and tiles.max() <= 1.0
    assert tiles.dtype == np.float32 and indicators.dtype == np.float32


def test_tiles_ahead_continue_across_the_start_line(env: StructuredCarRacing) -> None:
    env.reset(seed=TRACK_SEED)
    n = env.geometry.n_tiles  # type: ignore[union-attr]
    obs, _ = env.reset(seed=TRACK_SEED, options=StartConfig(tile=n - 4).to_dict())
    tiles = obs["tiles"]
    assert (np.diff(tiles[:, 1]) > 0.09).all()  # y keeps growing past tile n-1 to tiles 0..3
    assert np.abs(np.diff(tiles[:, 4])).max() < 0.05  # no heading jump at the seam


def test_turn_ahead_sees_the_bend_after_the_observed_tiles(env: StructuredCarRacing) -> None:
    env.reset(seed=TRACK_SEED)
    geometry = env.geometry
    assert geometry is not None
    headings = np.unwrap(geometry.headings)
    for tile in (20, 60, 120):
        obs, _ = env.reset(seed=TRACK_SEED, options=StartConfig(tile=tile).to_dict())
        expected = (headings[tile + 31] - headings[tile + 7]) / math.pi
        assert obs["indicators"][6] == pytest.approx(np.clip(expected, -1, 1), abs=1e-5)
