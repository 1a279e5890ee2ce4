"""The action-noise wrapper: levels, seeding, clipping, refusals, its doctest."""

from __future__ import annotations

import doctest

import gymnasium
import numpy as np
import pytest

import interpretrt.carracing.noise as noise_module
from interpretrt.carracing.env import StructuredCarRacing
from interpretrt.carracing.noise import NOISE_LEVELS, ActionNoise

ACTION = np.array([0.0, 0.5, 0.0], dtype=np.float32)


def noisy_actions(level: str, seed: int, noise_seed: int = 0, n: int = 400) -> np.ndarray:
    env = ActionNoise(StructuredCarRacing(), level=level, noise_seed=noise_seed)
    env.reset(seed=seed)
    out = np.stack([env.action(ACTION) for _ in range(n)])
    env.close()
    return out


def test_levels_have_the_documented_scales() -> None:
    assert NOISE_LEVELS == {"low": (0.1, 0.05, 0.05), "high": (0.3, 0.15, 0.15)}
    low, high = noisy_actions("low", 1), noisy_actions("high", 1)
    assert low[:, 0].std() == pytest.approx(0.1, rel=0.15)
    assert high[:, 0].std() == pytest.approx(0.3, rel=0.15)
    assert low[:, 1].std() == pytest.approx(0.05, rel=0.15)


def test_noisy_actions_stay_in_the_box() -> None:
    actions = noisy_actions("high", 2)
    assert actions.dtype == np.float32
    assert (actions[:, 0] >= -1).all() and (actions[:, 0] <= 1).all()
    assert (actions[:, 1:] >= 0).all() and (actions[:, 1:] <= 1).all()
    assert (actions[:, 2] == 0).mean() > 0.4  # a zero brake stays zero half the time


def test_seeded_from_reset() -> None:
    np.testing.assert_array_equal(noisy_actions("low", 5), noisy_actions("low", 5))
    assert not np.array_equal(noisy_actions("low", 5), noisy_actions("low", 6))
    assert not np.array_equal(noisy_actions("low", 5), noisy_actions("low", 5, noise_seed=1))


def test_noise_changes_the_drive() -> None:
    env = ActionNoise(gymnasium.make("interpret/StructuredCarRacing-v0"), level="high")
    env.reset(seed=3)
    clean = StructuredCarRacing()
    clean.reset(seed=3)
    for _ in range(20):
        noisy_obs, *_ = env.step(ACTION)
        clean_obs, *_ = clean.step(ACTION)
    assert not np.allclose(noisy_obs["tiles"], clean_obs["tiles"])


def test_bad_arguments_are_refused() -> None:
    with pytest.raises(ValueError, match=r"level must be one of \['high', 'low'\]"):
        ActionNoise(StructuredCarRacing(), level="medium")
    with pytest.raises(ValueError, match="noise_seed"):
        ActionNoise(StructuredCarRacing(), noise_seed=-1)


def test_docstring_example() -> None:
    failures, tried = doctest.testmod(noise_module)
    assert tried > 0 and failures == 0
