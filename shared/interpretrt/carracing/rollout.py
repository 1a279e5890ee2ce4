"""Rollouts: drive a policy for one episode and keep what a replay or a training run needs.

Holds `rollout(policy, track_seed, start, noise=None, max_steps=1000) -> Trajectory`, the
`Trajectory` record (per step the car pose, speed, action and readouts, the observations, and the
episode metrics; `to_dict()` is the compact JSON a browser replays), and `EpisodeSlot`, the one
place that starts an episode and applies a policy's action. The evaluation suite steps many slots
in lockstep with the same code, so a run gives the same result alone or in a batch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

import interpretrt.carracing  # noqa: F401  (registers the environment id)

# Imported here, not on first use: sandbox children (which cannot open files) get every module a
# rollout needs from the fork server's preload of this one.
from interpretrt.carracing.env import FRAMES_PER_DECISION, INFO_METRICS
from interpretrt.carracing.metric import DECISION_HZ
from interpretrt.carracing.noise import ActionNoise
from interpretrt.carracing.spaces import ACTION_HIGH, ACTION_LOW
from interpretrt.carracing.start import NOMINAL_START, StartConfig
from interpretrt.carracing.suite_conditions import MAX_STEPS

ENV_ID = "interpret/StructuredCarRacing-v0"
#: Simulated seconds per decision step (one action); physics runs at 50 frames per second.
STEP_SECONDS = 1.0 / DECISION_HZ
FRAMES_PER_STEP = FRAMES_PER_DECISION  # physics frames of 1/50 s per decision
TRAJECTORY_FORMAT_VERSION = 1
READOUTS = ("speed", "average_speed", "distance_to_centre", "angle")


class PolicyOutputError(RuntimeError):
    """The policy returned something that is not an action batch (wrong shape, NaN, inf)."""


def make_env() -> gym.Env:
    """One structured CarRacing environment without the passive checker (it costs per step)."""
    return gym.make(ENV_ID, disable_env_checker=True)


def check_actions(actions: object, batch: int) -> np.ndarray:
    """A policy's output as a float32 (batch, 3) array clipped into the action box.

    Raises:
        PolicyOutputError: on a wrong shape or a non-finite value.
    """
    array = np.asarray(actions, dtype=np.float32)
    if array.shape != (batch, 3):
        raise PolicyOutputError(
            f"the policy returned actions of shape {array.shape} for a batch of {batch}; "
            f"it must return ({batch}, 3) [steer, gas, brake]"
        )
    if not np.isfinite(array).all():
        row = int(np.argwhere(~np.isfinite(array))[0][0])
        raise PolicyOutputError(f"the policy returned a non-finite action (batch row {row})")
    return np.clip(array, ACTION_LOW, ACTION_HIGH)


@dataclass
class Trajectory:
    """One driven episode.

    Arrays have one row per step t, describing the state in which action t was chosen: `x`, `y`,
    `angle` (world pose), `speed`, `actions` (T, 3) as the policy chose them (clipped; action
    noise, if any, is added after), `readouts` (name ->
    (T,) array, the four numbers the paper's interface shows), and the observations `tiles`
    (T, 8, 7) and `indicators` (T, 7) for training use. `metrics` is `info["metrics"]`.
    """

    track_seed: int
    start: StartConfig
    noise: str | None
    x: np.ndarray
    y: np.ndarray
    angle: np.ndarray
    speed: np.ndarray
    actions: np.ndarray
    readouts: dict[str, np.ndarray]
    tiles: np.ndarray
    indicators: np.ndarray
    metrics: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.actions.shape[0])

    def to_dict(self) -> dict[str, Any]:
        """Compact JSON for a browser replay: column arrays rounded to what a screen can show."""
        return {
            "format": "interpretrt.trajectory",
            "version": TRAJECTORY_FORMAT_VERSION,
            "track_seed": self.track_seed,
            "start": self.start.to_dict(),
            "noise": self.noise,
            "dt": STEP_SECONDS,
            "steps": len(self),
            "pose": {
                "x": _rounded(self.x, 3),
                "y": _rounded(self.y, 3),
                "angle": _rounded(self.angle, 4),
            },
            "speed": _rounded(self.speed, 2),
            "actions": {
                "steer": _rounded(self.actions[:, 0], 3),
                "gas": _rounded(self.actions[:, 1], 3),
                "brake": _rounded(self.actions[:, 2], 3),
            },
            "readouts": {name: _rounded(values, 3) for name, values in self.readouts.items()},
            "metrics": _jsonable_metrics(self.metrics),
        }

    def to_demonstration(self, source: str) -> Any:
        """The (observation, action) pairs as an `interpretrt.demonstration.Demonstration`."""
        from interpretrt.demonstration import Demonstration

        return Demonstration(
            track_seed=self.track_seed, start=self.start, tiles=self.tiles,
            indicators=self.indicators, actions=self.actions, source=source,
            metrics=_jsonable_metrics(self.metrics),
        )


def _rounded(values: np.ndarray, digits: int) -> list[float]:
    rounded: list[float] = np.round(np.asarray(values, dtype=np.float64), digits).tolist()
    return rounded


def _jsonable_metrics(metrics: dict[str, Any]) -> dict[str, Any]:
    """Plain Python numbers (numpy scalars do not serialise), non-finite values as None."""
    clean: dict[str, Any] = {}
    for key, value in metrics.items():
        if isinstance(value, np.generic):
            value = value.item()
        if isinstance(value, float) and not math.isfinite(value):
            value = None
        clean[key] = value
    return clean


class EpisodeSlot:
    """One environment that runs one episode at a time: start it, feed it actions.

    The base environment is made once and reused; an episode with action noise wraps it in
    `ActionNoise` for that episode only.
    """

    def __init__(self) -> None:
        self.base = make_env()
        self.env: gym.Env = self.base
        self.observation: dict[str, np.ndarray] = {}
        self.steps = 0

    @property
    def unwrapped(self) -> Any:
        return self.base.unwrapped

    def begin(
        self,
        track_seed: int,
        start: StartConfig = NOMINAL_START,
        noise: str | None = None,
        noise_seed: int = 0,
        max_steps: int = MAX_STEPS,
    ) -> dict[str, np.ndarray]:
        """Reset onto `track_seed` at `start`; returns the first observation.

        Raises:
            ValueError: for a start the track cannot host (e.g. a tile past its end).
        """
        if not 1 <= max_steps <= MAX_STEPS:
            raise ValueError(f"max_steps must be in [1, {MAX_STEPS}], got {max_steps}")
        # The env reads its cutoff at every step, so one env serves runs of any length and ends
        # each with info["metrics"].
        self.unwrapped.max_episode_steps = int(max_steps)
        # The noise stream mixes noise_seed with the track seed (ActionNoise.reset), so each
        # noisy run is reproducible and several runs on one track differ.
        self.env = self.base if noise is None else self._noisy(noise, noise_seed)
        self.observation, _ = self.env.reset(seed=int(track_seed), options=start.to_dict())
        self.steps = 0
        return self.observation

    def _noisy(self, level: str, noise_seed: int) -> gym.Env:
        return ActionNoise(self.base, level=level, noise_seed=int(noise_seed))

    def step(self, action: np.ndarray) -> tuple[bool, dict[str, Any]]:
        """Apply one (already checked) action; returns (episode over, info)."""
        self.observation, _, terminated, truncated, info = self.env.step(action)
        self.steps += 1
        return bool(terminated or truncated), info

    @staticmethod
    def episode_metrics(info: dict[str, Any]) -> dict[str, Any]:
        """The episode's metrics from the last step's info."""
        return dict(info[INFO_METRICS])

    def close(self) -> None:
        self.base.close()


class ReportingSlot(EpisodeSlot):
    """An `EpisodeSlot` that tells `on_step(values)` of every state as the episode is driven,
    for a drive watched while it is computed. `values` is `[step, *STREAMED_STATE]`: the state in
    which action `step` was chosen (the trajectory's row `step`). It only reads the car, so a
    drive through it is the same drive as through a plain slot; `on_step` may raise to stop it.
    """

    def __init__(self, on_step: Any) -> None:
        super().__init__()
        self.on_step = on_step

    def step(self, action: np.ndarray) -> tuple[bool, dict[str, Any]]:
        car = self.unwrapped
        pose, values = car.car_pose(), car.readouts()
        self.on_step([self.steps, pose["x"], pose["y"], pose["angle"], pose["speed"],
                      values["average_speed"], values["distance_to_centre"], values["angle"]])
        return super().step(action)


#: The names of the numbers after `step` in a `ReportingSlot` report (the readouts' `speed` is
#: the pose's, so it is sent once; `road_angle` is the readout `angle`, the car's angle to the
#: road).
STREAMED_STATE = ("x", "y", "angle", "speed", "average_speed", "distance_to_centre",
                  "road_angle")


def rollout(
    policy: Any,
    track_seed: int,
    start: StartConfig = NOMINAL_START,
    noise: str | None = None,
    max_steps: int = MAX_STEPS,
    *,
    noise_seed: int = 0,
    slot: EpisodeSlot | None = None,
) -> Trajectory:
    """Drive `policy` (a BatchPolicy) for one episode and record every step.

    Raises:
        ValueError: for a start the track cannot host.
        PolicyOutputError: if the policy returns a bad action.
    """
    own_slot = slot is None
    slot = slot or EpisodeSlot()
    try:
        return _drive(policy, slot, track_seed, start, noise, noise_seed, max_steps)
    finally:
        if own_slot:
            slot.close()


def _drive(
    policy: Any, slot: EpisodeSlot, track_seed: int, start: StartConfig, noise: str | None,
    noise_seed: int, max_steps: int,
) -> Trajectory:
    observation = slot.begin(track_seed, start, noise, noise_seed, max_steps)
    car = slot.unwrapped
    poses: list[tuple[float, float, float, float]] = []
    readouts: dict[str, list[float]] = {name: [] for name in READOUTS}
    tiles, indicators, actions = [], [], []
    done, info = False, dict[str, Any]()
    while not done:
        pose = car.car_pose()
        poses.append((pose["x"], pose["y"], pose["angle"], pose["speed"]))
        for name, value in car.readouts().items():
            readouts.setdefault(name, []).append(float(value))
        tiles.append(observation["tiles"])
        indicators.append(observation["indicators"])
        action = check_actions(
            policy(observation["tiles"][None], observation["indicators"][None]), 1
        )[0]
        actions.append(action)
        done, info = slot.step(action)
        observation = slot.observation
    pose_array = np.asarray(poses, dtype=np.float64)
    return Trajectory(
        track_seed=int(track_seed), start=start, noise=noise,
        x=pose_array[:, 0], y=pose_array[:, 1], angle=pose_array[:, 2], speed=pose_array[:, 3],
        actions=np.asarray(actions, dtype=np.float32),
        readouts={name: np.asarray(values) for name, values in readouts.items()},
        tiles=np.asarray(tiles, dtype=np.float32),
        indicators=np.asarray(indicators, dtype=np.float32),
        metrics=slot.episode_metrics(info),
    )
