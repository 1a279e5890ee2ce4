"""StartConfig: the contract's fields, validation naming the field, the dict round trip."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from interpretrt.carracing.start import NOMINAL_START, StartConfig


def test_nominal_start_is_tile_zero_centred_speed_40() -> None:
    assert StartConfig(tile=0, lateral_offset=0.0, heading_offset=0.0, speed=40) == NOMINAL_START


def test_round_trip_through_json() -> None:
    start = StartConfig(fraction=0.25, lateral_offset=-0.1, heading_offset=0.3, speed=55)
    assert StartConfig.from_dict(json.loads(json.dumps(start.to_dict()))) == start
    assert StartConfig.from_dict(None) == StartConfig()


def test_numpy_numbers_become_plain_python() -> None:
    start = StartConfig(tile=np.int64(5), speed=np.float32(30.0))
    assert type(start.tile) is int and type(start.speed) is float
    json.dumps(start.to_dict())


@pytest.mark.parametrize(
    ("fields", "named"),
    [
        ({"tile": 3, "fraction": 0.5}, "at most one of 'tile' and 'fraction'"),
        ({"tile": -1}, "'tile'"),
        ({"tile": 1.5}, "'tile'"),
        ({"fraction": 1.0}, "'fraction'"),
        ({"fraction": -0.1}, "'fraction'"),
        ({"lateral_offset": 0.5}, r"'lateral_offset' must be a finite number in \[-0.4, 0.4\]"),
        ({"heading_offset": 4.0}, "'heading_offset'"),
        ({"speed": -1.0}, r"'speed' must be a finite number in \[0, 150\]"),
        ({"speed": 151.0}, "'speed'"),
        ({"speed": math.nan}, "'speed'"),
        ({"lateral_offset": math.inf}, "'lateral_offset'"),
        ({"speed": "fast"}, "'speed'"),
        ({"speed": True}, "'speed'"),
    ],
)
def test_refusals_name_the_field(fields: dict[str, object], named: str) -> None:
    with pytest.raises(ValueError, match=named):
        StartConfig(**fields)  # type: ignore[arg-type]


def test_from_dict_refuses_unknown_fields() -> None:
    with pytest.raises(ValueError, match="unknown field.*'velocity'"):
        StartConfig.from_dict({"velocity": 3})


def test_tile_index_checks_the_track_length() -> None:
    assert StartConfig(tile=10).tile_index(300) == 10
    assert StartConfig(fraction=0.5).tile_index(300) == 150
    assert StartConfig().tile_index(300) == 0
    with pytest.raises(ValueError, match=r"'tile' must be in \[0, 299\]"):
        StartConfig(tile=300).tile_index(300)
