"""The tests' payload factories: demonstrations built through the real `Demonstration` type."""

from __future__ import annotations

import numpy as np

from interpretrt.carracing.start import NOMINAL_START, StartConfig
from interpretrt.demonstration import Demonstration


def demonstration(steps: int = 50, *, seed: int = 0, track_seed: int = 0,
                  start: StartConfig = NOMINAL_START,
                  source: str = "teacher:test") -> Demonstration:
    """A well-formed demonstration of `steps` random, in-range states and actions; the same
    `seed` gives the same arrays."""
    rng = np.random.default_rng(seed)
    actions = np.stack([rng.uniform(-1, 1, steps), rng.uniform(0, 1, steps),
                        np.zeros(steps)], axis=1)
    return Demonstration(track_seed=track_seed, start=start,
                         tiles=rng.uniform(-1, 1, (steps, 8, 7)),
                         indicators=rng.uniform(-1, 1, (steps, 7)), actions=actions,
                         source=source)


def synthetic_demonstration(seed: int, steps: int = 120) -> Demonstration:
    """A demonstration whose steering follows the first tile (a rule training can fit), for
    the job-plumbing tests that train on it."""
    rng = np.random.default_rng(seed)
    tiles = rng.uniform(-0.5, 0.5, size=(steps, 8, 7))
    indicators = rng.uniform(0.0, 0.6, size=(steps, 7))
    steer = np.clip(-2.0 * tiles[:, 0, 0], -1, 1)
    actions = np.stack([steer, np.full(steps, 0.5), np.zeros(steps)], axis=1)
    return Demonstration(track_seed=1234, start=NOMINAL_START, tiles=tiles,
                         indicators=indicators, actions=actions, source="synthetic:plumbing")
