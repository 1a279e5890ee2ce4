"""The observation and action boxes have one definition (`interpretrt.carracing.spaces`), which
the environment, the demonstration format and the simulator's protocol all enforce."""

from __future__ import annotations

import numpy as np
import pytest

from interpretrt.carracing.env import StructuredCarRacing
from interpretrt.carracing.spaces import (
    ACTION_HIGH,
    ACTION_LOW,
    N_INDICATORS,
    N_TILE_FEATURES,
    N_TILES_AHEAD,
)
from interpretrt.simulator.protocol import ProtocolError, parse_action


def test_the_box_cannot_be_changed_by_an_importer() -> None:
    with pytest.raises(ValueError):
        ACTION_LOW[0] = -2.0


def test_the_environment_uses_the_boxes() -> None:
    env = StructuredCarRacing()
    np.testing.assert_array_equal(env.action_space.low, ACTION_LOW)
    np.testing.assert_array_equal(env.action_space.high, ACTION_HIGH)
    assert env.observation_space["tiles"].shape == (N_TILES_AHEAD, N_TILE_FEATURES)
    assert env.observation_space["indicators"].shape == (N_INDICATORS,)
    env.close()


@pytest.mark.parametrize("index", [0, 1, 2])
def test_the_simulator_refuses_an_action_just_outside_the_box(index: int) -> None:
    inside = ACTION_HIGH.astype(float).tolist()
    assert parse_action({"type": "action", "action": inside}) == tuple(inside)
    outside = list(inside)
    outside[index] = float(ACTION_LOW[index]) - 0.01
    with pytest.raises(ProtocolError):
        parse_action({"type": "action", "action": outside})
