"""The action-noise wrapper of the paper's "seen track, noisy" condition.

Holds `ActionNoise` and `NOISE_LEVELS`. The paper perturbs the policy's actions at two levels
without giving the scales; ours are Gaussian noise added to each component independently at every
decision step, then clipped back into the action box:

| level | steer sd | gas sd | brake sd |
|---|---|---|---|
| low  | 0.1 | 0.05 | 0.05 |
| high | 0.3 | 0.15 | 0.15 |

A brake sd of 0.05 seldom touches the brake of a car at speed (noise on a zero brake is clipped
at 0 half the time); the steer noise is what hurts, as a worn steering linkage would. Steer is a
wheel angle in radians with full lock at 0.4, so the high level's sd of 0.3 is three quarters of
the lock.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

#: Standard deviation of the Gaussian noise on (steer, gas, brake) per level.
NOISE_LEVELS: dict[str, tuple[float, float, float]] = {
    "low": (0.1, 0.05, 0.05),
    "high": (0.3, 0.15, 0.15),
}


class ActionNoise(gym.ActionWrapper):
    """Adds Gaussian noise to every action, then clips it into the action box.

    The noise stream is seeded from `reset(seed=...)` (mixed with `noise_seed`, so several noise
    streams can run on one track seed); a reset without a seed continues the stream.

    >>> import gymnasium as gym
    >>> import numpy as np
    >>> from interpretrt.carracing import ActionNoise
    >>> env = ActionNoise(gym.make("interpret/StructuredCarRacing-v0"), level="low")
    >>> obs, info = env.reset(seed=3)
    >>> env.action(np.array([0.0, 0.5, 0.0], dtype=np.float32)).round(3)
    array([-0.028,  0.526,  0.031], dtype=float32)
    >>> env.close()
    """

    def __init__(self, env: gym.Env[Any, Any], level: str = "low", noise_seed: int = 0) -> None:
        if level not in NOISE_LEVELS:
            raise ValueError(f"level must be one of {sorted(NOISE_LEVELS)}, got {level!r}")
        if isinstance(noise_seed, bool) or not isinstance(noise_seed, int) or noise_seed < 0:
            raise ValueError(f"noise_seed must be a non-negative int, got {noise_seed!r}")
        super().__init__(env)
        self.level = level
        self.noise_seed = noise_seed
        self.scale = np.array(NOISE_LEVELS[level], dtype=np.float64)
        self._rng = np.random.default_rng([noise_seed])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        if seed is not None:
            self._rng = np.random.default_rng([self.noise_seed, seed])
        return self.env.reset(seed=seed, options=options)

    def action(self, action: Any) -> np.ndarray:
        values = np.asarray(action, dtype=np.float64)
        noisy = values + self._rng.normal(0.0, self.scale)
        space = self.action_space
        return np.clip(noisy, space.low, space.high).astype(np.float32)  # type: ignore[attr-defined]  # it is a Box
