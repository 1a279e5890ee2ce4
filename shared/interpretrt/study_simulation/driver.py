"""A layperson at the gamepad: the scripted expert with a person's imperfections, set by a skill.

`DrivingSkill` holds what differs between people: how fast they dare to go, how late they brake
(they plan bends as if the car gripped and braked better than it does), how unsteady their
steering is, how late they react, and how often their attention lapses. `LaypersonDriver` drives
with it, one observation at a time, from the same observation a policy sees — over the live
WebSocket or in a local environment — and `practised()` gives the skill after one more practice
lap, since people get better at the controls while they practise.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from interpretrt.carracing.start import NOMINAL_START, StartConfig
from interpretrt.carracing.teachers import ExpertParams, Teacher, drive_demonstration, expert_policy
from interpretrt.demonstration import Demonstration

#: Decisions per second (the live drive and the metric run at 25 Hz).
DECISION_HZ = 25
_BASE = ExpertParams()


@dataclass(frozen=True)
class DrivingSkill:
    #: Highest speed the person goes for, normalised (speed / 100).
    max_speed: float
    #: Multiplies the grip and braking the person plans bends with: above 1 they come in too
    #: fast and brake late, below 1 they are early and careful.
    aggression: float
    #: Standard deviation of the slowly wandering steering error, radians of wheel angle.
    steer_noise: float
    #: Decision steps (1/25 s each) between seeing the road and acting on it.
    reaction_steps: int
    #: Mean seconds between lapses of attention (the car drifts off line); 0: none.
    lapse_every_s: float
    #: Share of the steering error a practice lap takes away, and speed it adds (normalised).
    practice_gain: float

    def practised(self) -> DrivingSkill:
        """The skill after one more practice lap: steadier, a little bolder, up to a ceiling."""
        return replace(self,
                       steer_noise=max(0.01, self.steer_noise * (1.0 - self.practice_gain)),
                       max_speed=min(1.0, self.max_speed + 0.25 * self.practice_gain))

    def params(self) -> ExpertParams:
        return replace(_BASE, max_speed=self.max_speed,
                       lateral_accel=_BASE.lateral_accel * self.aggression,
                       brake_decel=_BASE.brake_decel * self.aggression,
                       # a slow reactor who knows it looks further ahead (as DelayedTeacher does)
                       lookahead_base=_BASE.lookahead_base + 0.05 * self.reaction_steps)


class LaypersonDriver(Teacher):
    """Drives with a `DrivingSkill`; `reset(seed)` fixes every random choice of one drive."""

    name = "layperson"
    description = "The expert with a person's speed, late braking, unsteady hands and lapses."
    #: AR(1) coefficient of the steering error per step: a hand wobbles, it does not jitter.
    smoothing = 0.8
    #: Standard deviation of the pedal error (gas), a thumb on an analogue trigger.
    pedal_noise = 0.08
    #: How far (track units) a lapse of attention moves the aim point off the road's line.
    lapse_shift = 0.3

    def __init__(self, skill: DrivingSkill, stop_after: int | None = None) -> None:
        self.skill = skill
        self.stop_after = stop_after
        self._params = skill.params()

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._wobble = 0.0
        self._step = 0
        self._seen: deque[tuple[np.ndarray, np.ndarray]] = deque(
            maxlen=self.skill.reaction_steps + 1)
        self._lapse_until = -1
        self._lapse_side = 0.0
        self._next_lapse = self._draw_lapse()

    def _draw_lapse(self) -> int:
        if self.skill.lapse_every_s <= 0:
            return -1
        return self._step + int(self.rng.exponential(self.skill.lapse_every_s) * DECISION_HZ) + 25

    def act(self, tiles: np.ndarray, indicators: np.ndarray) -> np.ndarray:
        self._step += 1
        self._seen.append((np.asarray(tiles, np.float32), np.asarray(indicators, np.float32)))
        seen_tiles, seen_indicators = self._seen[0]
        shift = self._lapse(seen_tiles)
        action = expert_policy(seen_tiles[None], seen_indicators[None], self._params,
                               aim_shift=shift)[0]
        innovation = self.rng.normal(0.0, self.skill.steer_noise
                                     * math.sqrt(1.0 - self.smoothing ** 2))
        self._wobble = self.smoothing * self._wobble + innovation
        action[0] = np.clip(action[0] + self._wobble, -1.0, 1.0)
        if action[1] > 0:
            action[1] = np.clip(action[1] + self.rng.normal(0.0, self.pedal_noise), 0.0, 1.0)
        chosen: np.ndarray = action
        return chosen

    def _lapse(self, tiles: np.ndarray) -> float:
        if self._next_lapse < 0:
            return 0.0
        if self._step == self._next_lapse:
            self._lapse_until = self._step + int(self.rng.integers(15, 40))
            self._lapse_side = float(self.rng.choice([-1.0, 1.0]))
        if self._step < self._lapse_until:
            return self._lapse_side * self.lapse_shift
        if self._step == self._lapse_until:
            self._next_lapse = self._draw_lapse()
        return 0.0

    def wants_to_stop(self, step: int) -> bool:
        return self.stop_after is not None and step >= self.stop_after


def record_demonstration(skill: DrivingSkill, track_seed: int, start: StartConfig = NOMINAL_START,
                         seed: int = 0, max_steps: int = 1000,
                         stop_after: int | None = None) -> Demonstration:
    """One demonstration driven locally (no server), as the live drive would have recorded it."""
    return drive_demonstration(LaypersonDriver(skill, stop_after), track_seed, start, seed=seed,
                               max_steps=max_steps)


def record_npz(skill: DrivingSkill, track_seed: int, start: dict[str, object], seed: int,
               max_steps: int, stop_after: int | None) -> bytes:
    """`record_demonstration` as npz bytes, with plain arguments: what a worker process runs."""
    return record_demonstration(skill, track_seed, StartConfig.from_dict(dict(start)), seed,
                                max_steps, stop_after).to_npz()
