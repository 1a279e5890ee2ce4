"""Small deterministic BatchPolicies for the rollout, suite and service tests (no teacher).

Top-level functions, so that worker processes can build them from a picklable factory.
"""

from __future__ import annotations

import numpy as np


def centre_follower(tiles: np.ndarray, indicators: np.ndarray) -> np.ndarray:
    """Steer back to the centre line and along the road; hold a modest speed."""
    offset = tiles[:, 0, 0]  # positive: the car is left of the tile centre
    heading = tiles[:, 1, 4]  # positive: the road turns left
    speed = indicators[:, 0]
    steer = np.clip(4.0 * offset - 2.0 * heading, -1.0, 1.0)
    gas = np.where(speed < 0.35, 0.3, 0.0)
    brake = np.where(speed > 0.5, 0.2, 0.0)
    return np.stack([steer, gas, brake], axis=1).astype(np.float32)


def make_centre_follower() -> object:
    """A policy factory for `evaluate`."""
    return centre_follower


def small_mlp_artifact() -> bytes:
    """A small MLP policy artefact, cloned (briefly, in the sandbox) from the centre follower."""
    from interpretrt.carracing.rollout import rollout
    from interpretrt.policy.training import BCConfig, train

    demo = rollout(centre_follower, 3, max_steps=200).to_demonstration("teacher:centre")
    return train("mlp", [demo], BCConfig(n_batches=20, batch_size=64)).artifact
