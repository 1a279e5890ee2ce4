"""Scripted teachers: drivers you can plug in where a person with a gamepad would be.

Holds the expert controller (`expert_policy`, a vectorised BatchPolicy that reads only the
observation), the abstract `Teacher`, the layperson profiles layered on the expert (each one seeded,
documented imperfection), the registry `TEACHERS` and `drive_demonstration`, which runs a teacher
on a track and returns a `Demonstration`.

The expert is pure pursuit on the tile centres plus a speed plan:
- steering aims the front wheels at the tile whose distance is closest to a lookahead that grows
  with speed (0.3 + 0.3 x speed/100 track units), with the bicycle-model angle
  atan(2 L_wb sin(bearing) / d), L_wb the car's wheelbase, times `steer_gain`. The steer action is
  a wheel angle: CarRacing takes it as the front wheels' target angle in radians (positive =
  right) and the wheels stop at their joint limit of 0.4 rad, so the command is clipped there
  (anything beyond steers no harder);
- the target speed is the lowest of, over the 8 observed tiles, the cornering speed
  sqrt(a_lat / curvature) raised by what braking can shed before reaching that tile
  (v^2 + 2 a_brake d), and the same bound for the bend beyond the observed tiles (`turn_ahead`);
- gas closes the gap to the target but is cut as the steering grows (a rear-wheel-drive car that
  spins its wheels in a bend loses side grip); the brake is used below the wheel-locking 0.9.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from interpretrt.carracing.observation import SPEED_SCALE, TILE_SPACING, WHEEL_ANGLE_LIMIT
from interpretrt.carracing.start import NOMINAL_START, StartConfig
from interpretrt.carracing.track import TRACK_TURN_RATE, WORLD_PER_TRACK_UNIT
from interpretrt.demonstration import Demonstration

__all__ = [
    "TEACHERS",
    "ExpertParams",
    "ExpertTeacher",
    "Teacher",
    "drive_demonstration",
    "expert_policy",
]

#: The car's wheelbase in track units (front axle at +1.6, rear at -1.64 world units).
WHEELBASE = 3.24 / WORLD_PER_TRACK_UNIT
_TRACK_TO_SPEED = WORLD_PER_TRACK_UNIT / SPEED_SCALE  # track units/s -> normalised speed


@dataclass(frozen=True)
class ExpertParams:
    """The expert's knobs; the layperson profiles change some of them."""

    #: Largest target speed, normalised (speed / 100).
    max_speed: float = 1.0
    #: Lateral acceleration planned for in bends, track units / s^2 (the car holds about 3.6).
    lateral_accel: float = 5.5
    #: Deceleration the plan expects from braking, track units / s^2.
    brake_decel: float = 3.0
    #: Lookahead distance = base + per_speed x normalised speed, track units.
    lookahead_base: float = 0.3
    lookahead_per_speed: float = 0.3
    #: Multiplier on the pure-pursuit wheel angle; 1 is the geometric angle, the one that puts the
    #: car on the arc through the aim point. The expert turns its wheels twice that: a stiff
    #: pursuit that corrects quickly, which its look-ahead of up to 0.6 track units (six car
    #: lengths) would otherwise make slow. (Until #13 this was written 0.8 "of full lock", as if a
    #: steer of 1 were full lock; in radians it was 2. From the start line on tracks 0-9 gains of
    #: 0.8, 1.0, 1.25 and 2.0 give mean EAS 68.2, 69.1, 69.6 and 70.3, so the expert and the
    #: imperfections of the profiles built on it were kept as they were.)
    steer_gain: float = 2.0
    #: Gas ceiling when driving straight; it shrinks with (1 - |steer|)^2, steer the wheel angle in
    #: radians, so it is 0.36 of this at full lock and never zero: the car can always pull away.
    #: (Until #13 the ceiling followed the command before the lock, which reached 1 whenever the
    #: pursuit asked for 0.5 rad or more: standing on the grass 0.3 off the centre line, the
    #: expert then gave no gas at all and never moved.)
    max_gas: float = 1.0
    #: Shift of the aim point toward the inside of bends, track units per unit of normalised
    #: curvature (0 = follow the centre line; the corner-cutting profile sets it).
    corner_cut: float = 0.0
    #: Speed ceiling (normalised) while a wheel is on the grass or the car points away from the
    #: road by more than 0.6 rad.
    recovery_speed: float = 0.3


def expert_policy(
    tiles: np.ndarray,
    indicators: np.ndarray,
    params: ExpertParams | None = None,
    aim_shift: float | np.ndarray = 0.0,
) -> np.ndarray:
    """The expert as a BatchPolicy: ``(tiles (B, 8, 7), indicators (B, 7)) -> actions (B, 3)``.

    `aim_shift` moves the aim point sideways (track units, positive = to the car's right); the
    drifting profile uses it.
    """
    p = params or ExpertParams()
    tiles = np.asarray(tiles, dtype=np.float64)
    indicators = np.asarray(indicators, dtype=np.float64)
    x, y, kappa, dist = tiles[..., 0], tiles[..., 1], tiles[..., 3], tiles[..., 5]
    speed = indicators[:, 0]
    rows = np.arange(tiles.shape[0])

    lookahead = p.lookahead_base + p.lookahead_per_speed * speed
    miss = np.where(y > 0, np.abs(dist - lookahead[:, None]), np.inf)
    aim = np.argmin(miss, axis=1)
    # x > 0 means the tile lies to the car's right; a corner-cutter aims inside the bend
    aim_right = (
        x[rows, aim]
        + p.corner_cut * np.clip(-kappa[rows, aim], -1.0, 1.0)
        + np.broadcast_to(np.asarray(aim_shift, dtype=np.float64), speed.shape)
    )
    aim_ahead = y[rows, aim]
    bearing = np.arctan2(-aim_right, aim_ahead)  # radians, positive = aim point to the left
    reach = np.hypot(aim_right, aim_ahead) + 1e-6
    wheel_left = np.arctan(2.0 * WHEELBASE * np.sin(bearing) / reach)
    # an aim point behind the car (spun round, far off the road): full lock toward it
    wheel_left = np.where(np.cos(bearing) < 0, np.sign(bearing) * WHEEL_ANGLE_LIMIT, wheel_left)
    # The action is the wheels' target angle in radians (positive = right): past the joint limit
    # the wheels turn no further, so a demonstration never shows a command that does nothing.
    steer = np.clip(-p.steer_gain * wheel_left, -WHEEL_ANGLE_LIMIT, WHEEL_ANGLE_LIMIT)

    target = _target_speed(kappa, dist, indicators[:, 6], p)
    # recovering: on the grass (60% grip) or pointing well away from the road, slow right down
    astray = (indicators[:, 5] > 0) | (np.abs(tiles[:, 0, 4]) * math.pi > 0.6)
    target = np.where(astray, np.minimum(target, p.recovery_speed), target)
    gap = target - speed
    # the traction cut follows the wheels' real angle, at most the lock (see `max_gas`)
    gas_ceiling = p.max_gas * (1.0 - np.abs(steer)) ** 2
    gas = np.where(gap > 0, np.clip(gap * 10.0, 0.0, gas_ceiling), 0.0)
    brake = np.where(gap < -0.03, np.clip(-gap * 5.0, 0.0, 0.8), 0.0)
    return np.stack([steer, gas, brake], axis=1).astype(np.float32)


def _target_speed(
    kappa: np.ndarray, dist: np.ndarray, turn_ahead: np.ndarray, p: ExpertParams
) -> np.ndarray:
    """Normalised target speed from the curvature ahead (see the module docstring)."""
    bend = np.abs(kappa) * TRACK_TURN_RATE / TILE_SPACING  # rad per track unit
    corner = p.lateral_accel / np.maximum(bend, 1e-3)  # v^2, (track units / s)^2
    reachable = np.sqrt(corner + 2.0 * p.brake_decel * np.maximum(dist, 0.0)).min(axis=1)
    beyond = np.abs(turn_ahead) * math.pi / (24 * TILE_SPACING)
    beyond_v = np.sqrt(p.lateral_accel / np.maximum(beyond, 1e-3) + 2.0 * p.brake_decel * 0.84)
    speeds: np.ndarray = np.minimum(np.minimum(reachable, beyond_v) * _TRACK_TO_SPEED,
                                    p.max_speed)
    return speeds


class Teacher(ABC):
    """A scripted driver. Subclasses set `name` and `description`."""

    name: str = "teacher"
    description: str = ""

    def reset(self, seed: int | None = None) -> None:
        """Start a new demonstration; `seed` fixes every random choice the teacher makes."""
        self.rng = np.random.default_rng(seed)

    @abstractmethod
    def act(self, tiles: np.ndarray, indicators: np.ndarray) -> np.ndarray:
        """One action (3,) float32 for one observation (tiles (8, 7), indicators (7,))."""

    def wants_to_stop(self, step: int) -> bool:
        """True when the teacher ends its demonstration before the episode ends."""
        return False


class ExpertTeacher(Teacher):
    """The expert controller, one observation at a time."""

    name = "expert"
    description = "Pure pursuit on the tile centres with a speed plan that slows for bends."
    params = ExpertParams()

    def act(self, tiles: np.ndarray, indicators: np.ndarray) -> np.ndarray:
        action: np.ndarray = expert_policy(tiles[None], indicators[None], self.params)[0]
        return action


class SlowTeacher(ExpertTeacher):
    name = "slow"
    description = "Too careful: never faster than 30 and gentle on the gas."
    params = replace(ExpertParams(), max_speed=0.3, max_gas=0.2)


class FastTeacher(ExpertTeacher):
    name = "fast"
    description = (
        "Too fast: plans bends as if the car gripped 60% better and brakes late, so it runs "
        "wide in sharp bends and recovers."
    )
    params = replace(ExpertParams(), lateral_accel=9.0, brake_decel=5.0)


class CornerCutter(ExpertTeacher):
    name = "corner_cutter"
    description = "Cuts corners: aims up to 0.3 track units inside bends, wheels on the grass."
    params = replace(ExpertParams(), corner_cut=0.3)


class DelayedTeacher(ExpertTeacher):
    """Reacts late: acts on what it saw 1 to 3 decision steps (0.04-0.12 s) ago, and, like a
    person who knows it, steers more gently with a longer look ahead."""

    name = "delayed"
    description = "Slow reactions: acts on the observation of 1-3 steps (0.04-0.12 s) ago."
    params = replace(ExpertParams(), steer_gain=1.5, lookahead_base=0.45)

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.delay = int(self.rng.integers(1, 4))
        self._seen: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=self.delay + 1)

    def act(self, tiles: np.ndarray, indicators: np.ndarray) -> np.ndarray:
        self._seen.append((tiles, indicators))
        old_tiles, old_indicators = self._seen[0]
        return super().act(old_tiles, old_indicators)


class ShakyTeacher(ExpertTeacher):
    """Unsteady hands: the expert's steering plus smoothed Gaussian noise."""

    name = "shaky"
    description = ("Unsteady steering: the expert's steer plus slowly varying noise (sd 0.2 rad, "
                   "half the full lock).")
    noise_sd = 0.2  # radians of wheel angle: the full lock is 0.4
    smoothing = 0.7  # AR(1) coefficient per step: the hand wobbles, it does not jitter

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._wobble = 0.0

    def act(self, tiles: np.ndarray, indicators: np.ndarray) -> np.ndarray:
        action = super().act(tiles, indicators)
        innovation = self.rng.normal(0.0, self.noise_sd * math.sqrt(1 - self.smoothing**2))
        self._wobble = self.smoothing * self._wobble + innovation
        action[0] = np.clip(action[0] + self._wobble, -1.0, 1.0)
        return action


class DrifterTeacher(ExpertTeacher):
    """Drifts off the road now and then, notices, and steers back."""

    name = "drifter"
    description = (
        "Loses attention: every 3-6 s aims 0.35 track units to one side for 1-2 s, so the car "
        "drifts onto the grass, then recovers."
    )
    drift = 0.35

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self._step = 0
        self._schedule_next()

    def _schedule_next(self) -> None:
        self._drift_at = self._step + int(self.rng.integers(75, 150))
        self._drift_len = int(self.rng.integers(25, 51))
        self._drift_side = float(self.rng.choice([-1.0, 1.0]))

    def act(self, tiles: np.ndarray, indicators: np.ndarray) -> np.ndarray:
        self._step += 1
        shift = 0.0
        if self._drift_at <= self._step < self._drift_at + self._drift_len:
            shift = self._drift_side * self.drift
        elif self._step >= self._drift_at + self._drift_len:
            self._schedule_next()
        action: np.ndarray = expert_policy(tiles[None], indicators[None], self.params,
                                           aim_shift=shift)[0]
        return action


class PartialTeacher(ExpertTeacher):
    """Shows one stretch of track: drives like the expert but stops after 3-10 s."""

    name = "partial"
    description = "Demonstrates one segment only: stops after 3-10 s (75-250 steps)."

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.budget = int(self.rng.integers(75, 251))

    def wants_to_stop(self, step: int) -> bool:
        return step >= self.budget


class GamepadTeacher(Teacher):
    """A person on a gamepad, of another family than the expert and the offline structures.

    Nothing here is pure pursuit or a curvature speed plan: it steers by presses of the stick
    towards the road four to six tiles ahead (nothing inside a dead band, a light press, a firm
    one when far out, never a proportional angle), pulls the gas trigger part way or not at all to
    hold a cruise speed, drops to a corner speed when it sees a sharp corner coming, and dabs the
    brake when too fast. Every decision uses what it saw 3-5 steps (0.12-0.2 s) ago, and a press
    is held for at least 3 steps. About 29 average speed on tracks 0-3 (below the paper's practice
    bar of 42), off the road about 2 s a lap. The constants were set so (docs/teachers.md).
    """

    name = "gamepad"
    description = ("A person on a gamepad: reacts 0.12-0.2 s late, presses the stick (dead band, "
                   "light, firm), gas and brake triggers on or off.")
    #: Track units from the aimed road centre inside which the stick is left alone.
    dead_band = 0.03
    #: Beyond this the firm press.
    firm_error = 0.2
    light_press = 0.06  # radians of wheel angle (the lock is 0.4)
    firm_press = 0.2
    hold_steps = 3
    look_tiles = [4, 5, 6]
    min_delay, max_delay = 3, 5  # decision steps of 0.04 s
    cruise_range = (0.30, 0.38)  # speed / 100 the trigger holds, drawn per demonstration
    corner_range = (0.20, 0.25)
    gas_press = 0.3  # how far the trigger goes when pulled
    brake_press = 0.1

    def reset(self, seed: int | None = None) -> None:
        super().reset(seed)
        self.delay = int(self.rng.integers(self.min_delay, self.max_delay + 1))
        self.cruise = float(self.rng.uniform(*self.cruise_range))
        self.corner_speed = float(self.rng.uniform(*self.corner_range))
        self._seen: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=self.delay + 1)
        self._steer, self._held = 0.0, 0

    def _stick(self, tiles: np.ndarray) -> float:
        # > 0: the road a few tiles down lies to the right
        error = float(tiles[self.look_tiles, 0].mean())
        if abs(error) < self.dead_band:
            return 0.0
        size = self.firm_press if abs(error) > self.firm_error else self.light_press
        return math.copysign(size, error)

    def act(self, tiles: np.ndarray, indicators: np.ndarray) -> np.ndarray:
        self._seen.append((np.array(tiles), np.array(indicators)))
        seen_tiles, seen_indicators = self._seen[0]
        wanted = self._stick(seen_tiles)
        self._held += 1
        if wanted != self._steer and self._held >= self.hold_steps:
            self._steer, self._held = wanted, 0
        speed = float(seen_indicators[0])
        on_grass = seen_indicators[5] > 0
        corner_ahead = bool((seen_tiles[1:6, 6] > 0).any())
        limit = 0.2 if on_grass else (self.corner_speed if corner_ahead else self.cruise)
        brake = self.brake_press if speed > limit + 0.08 else 0.0
        gas = self.gas_press if speed < limit and brake == 0.0 else 0.0
        return np.array([self._steer, gas, brake], dtype=np.float32)


#: Every teacher by name; each value builds a fresh teacher.
TEACHERS: dict[str, Callable[[], Teacher]] = {
    cls.name: cls
    for cls in (
        ExpertTeacher,
        DelayedTeacher,
        ShakyTeacher,
        SlowTeacher,
        FastTeacher,
        CornerCutter,
        DrifterTeacher,
        PartialTeacher,
        GamepadTeacher,
    )
}


def drive_demonstration(
    teacher: Teacher | str,
    track_seed: int,
    start: StartConfig = NOMINAL_START,
    seed: int = 0,
    max_steps: int = 1000,
) -> Demonstration:
    """Let `teacher` drive one episode and record it as a Demonstration.

    The teacher is reset with `seed`; the run ends when the episode ends, after `max_steps`
    decisions, or when the teacher stops. `metrics` holds the episode metrics of the run as
    driven (a run the teacher cut short is scored like any unfinished run).
    """
    from interpretrt.carracing.env import StructuredCarRacing  # Box2D only when driving

    if isinstance(teacher, str):
        if teacher not in TEACHERS:
            raise ValueError(f"unknown teacher {teacher!r}; choose one of {sorted(TEACHERS)}")
        teacher = TEACHERS[teacher]()
    env = StructuredCarRacing(max_episode_steps=max_steps)
    try:
        teacher.reset(seed)
        obs, _ = env.reset(seed=track_seed, options=start.to_dict())
        tiles, indicators, actions = [], [], []
        for step in range(max_steps):
            if teacher.wants_to_stop(step):
                break
            action = np.clip(
                teacher.act(obs["tiles"], obs["indicators"]),
                env.action_space.low,
                env.action_space.high,
            )
            tiles.append(obs["tiles"])
            indicators.append(obs["indicators"])
            actions.append(action)
            obs, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                break
        metrics = env.current_metrics()
    finally:
        env.close()
    return Demonstration(
        track_seed=track_seed,
        start=start,
        tiles=np.stack(tiles),
        indicators=np.stack(indicators),
        actions=np.stack(actions),
        source=f"teacher:{teacher.name}",
        metrics=metrics,
    )
