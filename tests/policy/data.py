"""Synthetic (state, action) data for the training tests: a known lane-keeping rule plus noise."""

from __future__ import annotations

import numpy as np


def synthetic_arrays(n: int = 4000, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    tiles = np.zeros((n, 8, 7), dtype=np.float32)
    tiles[:, :, 0] = rng.uniform(-0.2, 0.2, (n, 1))
    tiles[:, :, 1] = np.linspace(0.05, 0.6, 8)
    tiles[:, :, 4] = rng.uniform(-0.3, 0.3, (n, 1))
    tiles[:, :, 6] = (rng.random((n, 1)) > 0.7).astype(np.float32)
    indicators = np.zeros((n, 7), dtype=np.float32)
    indicators[:, 0] = rng.uniform(0.0, 0.9, n)
    steer = np.clip(2.0 * tiles[:, 0, 0] - 0.8 * tiles[:, 2, 4], -1, 1)
    target = np.where(tiles[:, :, 6].max(axis=1) > 0, 0.3, 0.7)
    gas = np.clip((target - indicators[:, 0]) * 3.0, 0, 1)
    brake = np.clip((indicators[:, 0] - target) * 3.0, 0, 1)
    actions = np.stack([steer, gas, brake], axis=1).astype(np.float32)
    actions += rng.normal(0, 0.01, actions.shape).astype(np.float32)
    return tiles, indicators, np.clip(actions, [-1, 0, 0], [1, 1, 1]).astype(np.float32)
