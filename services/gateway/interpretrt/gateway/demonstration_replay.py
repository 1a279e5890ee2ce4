"""Replaying a demonstration's actions in the environment, for what the recording lacks.

A demonstration records the T observations its actions were chosen from and the actions, but no
rewards and not the observation after the last action. `replay` drives the recorded actions
from the recorded start on the recorded track and keeps what a dataset needs: the reward of each
step, the final observation, how the episode ended, and whether the replay saw the observations
the driver saw (it does, bit for bit, for a drive recorded by this code on this machine).

Box2D is imported on the first replay, not with the gateway.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from interpretrt.demonstration import Demonstration


@dataclass(frozen=True)
class Replay:
    """What replaying one demonstration gave.

    Attributes:
        rewards: float64 (T,), the environment's reward for each recorded action; NaN for the
            actions it did not take (after it ended the episode; all, if it could not start).
        final_tiles, final_indicators: the observation after the last action the environment
            took (the recorded last one if it took none).
        steps: actions the environment took (T unless it ended the episode sooner).
        terminated: the environment terminated the episode (lap complete, or hopeless) on the
            demonstration's last action.
        max_difference: the largest absolute difference between a replayed and a recorded
            observation value, over the steps both have (0.0: the replay saw what was recorded;
            None: nothing was replayed).
        problem: why the environment could not replay the demonstration at all (its start does
            not fit the track), or None.
    """

    rewards: np.ndarray
    final_tiles: np.ndarray
    final_indicators: np.ndarray
    steps: int
    terminated: bool
    max_difference: float | None
    problem: str | None = None

    @property
    def reproduced(self) -> bool:
        """The replay took every action and saw exactly the recorded observations."""
        return self.steps == len(self.rewards) and self.max_difference == 0.0

    def summary(self) -> dict[str, Any]:
        """The JSON an episode's metadata carries about its replay."""
        return {"reproduced": self.reproduced, "steps": self.steps,
                "max_observation_difference": self.max_difference, "problem": self.problem}


def replay(demo: Demonstration) -> Replay:
    """Drive `demo`'s actions from its start in an environment of its own; see `Replay`.

    A fresh environment each time (about 1 ms to make, against 20-50 ms for the reset's track)
    makes a demonstration's replay independent of whatever was replayed before it.
    """
    from interpretrt.carracing.env import StructuredCarRacing

    # The registered spec's defaults (1000-step cutoff, hopeless runs ended), unwrapped: the
    # dynamics are the env's own, without a wrapper's per-step checks.
    env = StructuredCarRacing()
    try:
        return _drive(env, demo)
    finally:
        env.close()


def _drive(env: Any, demo: Demonstration) -> Replay:
    total = len(demo)
    try:
        observation, _ = env.reset(seed=int(demo.track_seed), options=demo.start.to_dict())
    except ValueError as error:  # an upload's start tile beyond this track's last tile
        return Replay(rewards=np.full(total, np.nan), final_tiles=demo.tiles[-1],
                      final_indicators=demo.indicators[-1], steps=0, terminated=False,
                      max_difference=None,
                      problem=f"the environment cannot start this demonstration: {error}")
    rewards = np.full(total, np.nan, dtype=np.float64)
    difference = _difference(observation, demo, 0)
    steps, terminated = 0, False
    for step in range(total):
        observation, reward, terminated, truncated, _ = env.step(demo.actions[step])
        rewards[step], steps = reward, step + 1
        if step + 1 < total:
            difference = max(difference, _difference(observation, demo, step + 1))
        if terminated or truncated:
            break
    return Replay(rewards=rewards, final_tiles=observation["tiles"],
                  final_indicators=observation["indicators"], steps=steps,
                  terminated=bool(terminated) and steps == total, max_difference=difference)


def _difference(observation: dict[str, np.ndarray], demo: Demonstration, step: int) -> float:
    return float(max(np.max(np.abs(observation["tiles"] - demo.tiles[step])),
                     np.max(np.abs(observation["indicators"] - demo.indicators[step]))))
