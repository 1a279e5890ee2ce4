"""`StructuredCarRacing`: Gymnasium's CarRacing with a structured observation and no pixels.

Holds the environment class and its registration helper. The physics, the track generator and the
car are CarRacing's own (Box2D); this module replaces what sits around them: the observation
(`observation.py`), start configurations (`start.py`), progress and the metric (`metric.py`), the
action check, and the step, which no longer renders a 96x96 image unless a render mode asks for one.
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import EzPickle

from interpretrt.carracing.metric import (
    CUTOFF_STEPS,
    DECISION_HZ,
    ProgressTracker,
    episode_metrics,
)
from interpretrt.carracing.observation import (
    N_INDICATORS,
    N_TILE_FEATURES,
    N_TILES_AHEAD,
    ObservationBuilder,
    indicators_from_state,
)
from interpretrt.carracing.spaces import ACTION_HIGH, ACTION_LOW
from interpretrt.carracing.start import NOMINAL_START, StartConfig
from interpretrt.carracing.track import TRACK_HALF_WIDTH, TrackGeometry, wrap_angle

with warnings.catch_warnings():
    # Box2D's SWIG bindings warn about their own types when first imported (Python 3.11+)
    warnings.filterwarnings("ignore", r"builtin type .* has no __module__", DeprecationWarning)
    from gymnasium.envs.box2d.car_dynamics import Car
    from gymnasium.envs.box2d.car_racing import FPS, PLAYFIELD, CarRacing, FrictionDetector

#: Physics frames (1/50 s each) per decision: decisions run at 25 Hz.
FRAMES_PER_DECISION = FPS // DECISION_HZ
#: Reward charged per decision step, so that finishing sooner earns more.
TIME_COST = 0.1
_ACTION_RANGES = (("steer", -1.0, 1.0), ("gas", 0.0, 1.0), ("brake", 0.0, 1.0))
_DT = 1.0 / FPS


#: The key of the episode's metrics in the last step's `info` (not "episode": Gymnasium's
#: `RecordEpisodeStatistics` writes that one and refuses to find it taken).
INFO_METRICS = "metrics"


class StructuredCarRacing(CarRacing):
    """CarRacing driven from a structured observation of the track ahead.

    ## Description
    Gymnasium's CarRacing (Box2D physics, its random track generator, its rear-wheel-drive car)
    with the observation of the InterPReT paper instead of pixels: the 8 track tiles ahead of the
    car and 7 indicators. One track seed always gives the same track. Nothing is drawn unless a
    render mode is set, which makes a step about 40 times cheaper than CarRacing-v3's.

    ## Action Space
    `Box([-1, 0, 0], [1, 1, 1], float32)`: steer, gas, brake. Steer is CarRacing's: the front
    wheels' target angle in radians, positive = right; the wheels stop at their joint limit of
    0.4 rad, so -0.4 is already full left and +0.4 full right (0.4, 0.7 and 1 give the same full
    lock). Each action is held for 2 physics frames (decisions at 25 Hz). An action of the wrong
    shape, a non-finite component or one outside its range raises `ValueError`.

    ## Observation Space
    `Dict(tiles=Box(-1, 1, (8, 7), float32), indicators=Box(-1, 1, (7,), float32))`; the slot
    table is `observation.TILE_SLOTS` / `observation.INDICATOR_SLOTS` (rendered in
    docs/environment.md). Tiles: 0 x, 1 y, 2 offset, 3 curvature, 4 theta, 5 distance, 6 border.
    Indicators: 0 speed / 100, 1 heading / pi, 2 yaw rate, 3 lateral velocity, 4 wheel angle,
    5 share of wheels on grass, 6 turn ahead. Lengths are in track units (the road is 0.4 wide);
    every value is clipped into [-1, 1].

    ## Rewards
    Progress gained on the 1000-per-lap scale (see `metric.ProgressTracker`: only forward moves
    of at most 3 tiles per step count, each tile once) minus 0.1 per decision step.

    ## Starting State
    `reset(seed=track_seed, options=StartConfig(...).to_dict())`: the car starts on the chosen
    tile (or fraction of the lap), shifted sideways and turned as asked, rolling at the asked
    speed with its wheels spinning to match. Without options: `NOMINAL_START` (tile 0, centred,
    speed 40). Impossible starts raise `ValueError` naming the field.

    ## Episode End
    Terminated when the lap from the start tile is complete, or early when the run is hopeless:
    no progress for 10 s, or the car beyond CarRacing's playfield. Truncated after
    `max_episode_steps` decisions (default 1000 = 40 s, which the registered spec also says; set
    `env.unwrapped.max_episode_steps` for shorter runs: a shorter `TimeLimit` from
    `gymnasium.make(..., max_episode_steps=N)` cuts the run off before the env can score it,
    so that step carries no metrics). At the last step
    `info["metrics"]` holds eas, progress, tiles_covered, n_tiles, time_s, off_track_s,
    completed, steps and ended_early; an unfinished or hopeless run is scored over the full
    40 s. (`info["episode"]` is left to Gymnasium's `RecordEpisodeStatistics`.)

    ## Arguments
    * `render_mode`: None (default, nothing drawn), "rgb_array" or "human".
    * `max_episode_steps`: decisions before truncation, 1 to 1000 (default 1000).
    * `end_hopeless`: end runs early as described above (default True).

    ## Version History
    * v0: initial version (Gymnasium CarRacing-v3 physics, 25 Hz decisions).
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": DECISION_HZ}
    action_space: spaces.Box  # narrower than gymnasium's Space: callers clip to its bounds

    def __init__(
        self,
        render_mode: str | None = None,
        max_episode_steps: int = CUTOFF_STEPS,
        end_hopeless: bool = True,
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode must be None, 'rgb_array' or 'human', got {render_mode!r}"
            )
        if (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, int)
            or not 1 <= max_episode_steps <= CUTOFF_STEPS
        ):
            raise ValueError(
                f"max_episode_steps must be an int in [1, {CUTOFF_STEPS}], "
                f"got {max_episode_steps!r}"
            )
        super().__init__(render_mode=render_mode, continuous=True)
        EzPickle.__init__(self, render_mode, max_episode_steps, end_hopeless)
        self.max_episode_steps = max_episode_steps
        self.end_hopeless = bool(end_hopeless)
        self.observation_space = spaces.Dict(
            {
                "tiles": spaces.Box(-1.0, 1.0, (N_TILES_AHEAD, N_TILE_FEATURES), np.float32),
                "indicators": spaces.Box(-1.0, 1.0, (N_INDICATORS,), np.float32),
            }
        )
        self.action_space = spaces.Box(ACTION_LOW.copy(), ACTION_HIGH.copy(), dtype=np.float32)
        self.geometry: TrackGeometry | None = None
        self.start_config: StartConfig = NOMINAL_START
        self.start_tile = 0
        self._builder: ObservationBuilder | None = None
        self._tracker: ProgressTracker | None = None
        self._done = False
        self._ended_early = False

    # ----------------------------------------------------------------------------- episode
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        start = _start_from_options(options)
        super(CarRacing, self).reset(seed=seed)  # gym.Env.reset: seeds np_random only
        self._destroy()
        self.car = None
        self.world.contactListener_bug_workaround = FrictionDetector(
            self, self.lap_complete_percent
        )
        self.world.contactListener = self.world.contactListener_bug_workaround
        self.reward = self.prev_reward = 0.0
        self.tile_visited_count = 0
        self.t = 0.0
        self.new_lap = False
        self.road_poly = []
        while not self._create_track():
            pass  # CarRacing's generator fails now and then; it retries with fresh randomness
        geometry = TrackGeometry.from_track(self.track)
        try:
            tile = start.tile_index(geometry.n_tiles)
        except ValueError:
            self._destroy_road()
            raise
        self.geometry, self.start_config, self.start_tile = geometry, start, tile
        self._place_car(geometry, tile, start)
        self._builder = ObservationBuilder(geometry)
        self._builder.reset(tile)
        self._tracker = ProgressTracker(geometry.n_tiles, start_tile=tile)
        self._done = False
        self._ended_early = False
        if self.render_mode == "human":
            self.render()
        return self._observation(), {"start_tile": tile, "n_tiles": geometry.n_tiles}

    def _destroy_road(self) -> None:
        road: list[Any] = self.road or []  # CarRacing's Box2D bodies (None before a reset)
        for body in road:
            self.world.DestroyBody(body)
        self.road = []  # type: ignore[assignment]  # gymnasium types it by its None at start

    def _place_car(self, geometry: TrackGeometry, tile: int, start: StartConfig) -> None:
        """Create the car on `tile` as `start` asks, already rolling without wheel slip."""
        x, y, angle = geometry.pose_on_tile(tile, start.lateral_offset, start.heading_offset)
        car = Car(self.world, angle, x, y)
        forward = (-math.sin(angle), math.cos(angle))
        velocity = (start.speed * forward[0], start.speed * forward[1])
        car.hull.linearVelocity = velocity
        for wheel, anchor in zip(car.wheels, _wheel_anchors(car), strict=True):
            # Car() places wheels unrotated around the hull; put them where the joints hold them
            wheel.position = car.hull.GetWorldPoint(anchor)
            wheel.angle = angle
            wheel.linearVelocity = velocity
            wheel.omega = start.speed / wheel.wheel_rad
        self.car = car
        # a zero-length step runs collision detection only, so the wheels learn which road tiles
        # they touch before the first observation
        self.world.Step(0.0, 6 * 30, 2 * 30)

    def step(
        self, action: Any
    ) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self.car is None or self._tracker is None or self._builder is None:
            raise RuntimeError("call reset() before step()")
        if self._done:
            raise RuntimeError("the episode has ended; call reset() before stepping again")
        steer, gas, brake = check_action(action)
        car = self.car
        car.steer(-steer)
        car.gas(gas)
        car.brake(brake)
        for _ in range(FRAMES_PER_DECISION):
            car.step(_DT)
            self.world.Step(_DT, 6 * 30, 2 * 30)
            self.t += _DT
        position = car.hull.position
        pos = np.array((position[0], position[1]))
        tile = self._builder.locate(pos)
        off_track = abs(self._builder.offset_from_centre(pos)) > TRACK_HALF_WIDTH
        tracker = self._tracker
        reward = tracker.update(tile, off_track) - TIME_COST
        observation = self._observation(pos)
        outside = abs(pos[0]) > PLAYFIELD or abs(pos[1]) > PLAYFIELD
        hopeless = self.end_hopeless and (outside or tracker.stalled)
        terminated = tracker.completed or hopeless
        truncated = not terminated and tracker.steps >= self.max_episode_steps
        info: dict[str, Any] = {}
        if terminated or truncated:
            self._done = True
            self._ended_early = hopeless and not tracker.completed
            info[INFO_METRICS] = episode_metrics(tracker, ended_early=self._ended_early)
        if self.render_mode == "human":
            self.render()
        return observation, reward, terminated, truncated, info

    # ------------------------------------------------------------------------- observation
    def _observation(self, pos: np.ndarray | None = None) -> dict[str, np.ndarray]:
        assert self.car is not None and self._builder is not None
        hull = self.car.hull
        if pos is None:
            position = hull.position
            pos = np.array((position[0], position[1]))
        angle = hull.angle
        velocity = hull.linearVelocity
        vx, vy = velocity[0], velocity[1]
        # the car's left axis is (-cos a, -sin a): its forward axis (-sin a, cos a) turned left
        lateral = -vx * math.cos(angle) - vy * math.sin(angle)
        wheels = self.car.wheels
        off_road = (
            (not wheels[0].tiles) + (not wheels[1].tiles)
            + (not wheels[2].tiles) + (not wheels[3].tiles)
        ) * 0.25
        indicators = indicators_from_state(
            speed=math.hypot(vx, vy),
            angle=angle,
            angular_velocity=hull.angularVelocity,
            lateral_velocity=lateral,
            wheel_angle=wheels[0].joint.angle,
            off_road=off_road,
            turn_ahead=self._builder.turn_ahead(),
        )
        return {"tiles": self._builder.tiles(pos, angle), "indicators": indicators}

    # ------------------------------------------------------- what the simulator service reads
    def car_pose(self) -> dict[str, float]:
        """The car in world units: position, Box2D angle (rad, 0 = facing +y, CCW positive) and
        speed (the readout's scale)."""
        hull = self._require_car().hull
        velocity = hull.linearVelocity
        return {
            "x": float(hull.position[0]),
            "y": float(hull.position[1]),
            "angle": float(hull.angle),
            "speed": float(math.hypot(velocity[0], velocity[1])),
        }

    def readouts(self) -> dict[str, float]:
        """What the driving page shows: speed (world units/s), average speed (progress so far per
        second so far, the EAS scale), signed distance to the centre line (track units, positive =
        left) and the car's angle to the road (rad, positive = turned left)."""
        car = self._require_car()
        assert self._builder is not None and self._tracker is not None and self.geometry
        position = car.hull.position
        pos = np.array((position[0], position[1]))
        road = float(self.geometry.headings[self._builder.tile])
        velocity = car.hull.linearVelocity
        return {
            "speed": float(math.hypot(velocity[0], velocity[1])),
            "average_speed": float(self._tracker.average_speed()),
            "distance_to_centre": self._builder.offset_from_centre(pos),
            "angle": float(wrap_angle(car.hull.angle + math.pi / 2 - road)),
        }

    def track_geometry(self) -> dict[str, Any]:
        """The current track, JSON-friendly (world units): tile polygons, centre line, headings,
        curvature, border flags, road width, n_tiles, bounds, plus the start tile."""
        if self.geometry is None:
            raise RuntimeError("call reset() before track_geometry()")
        return {**self.geometry.to_dict(), "start_tile": self.start_tile}

    def progress_state(self) -> dict[str, Any]:
        """Progress so far: start tile, nearest tile, tiles covered, progress (1000 per lap),
        completed, steps, time and off-track time (s), steps since progress last grew."""
        if self._tracker is None:
            raise RuntimeError("call reset() before progress_state()")
        return self._tracker.state()

    def current_metrics(self) -> dict[str, Any]:
        """The episode metrics so far (what `info["metrics"]` holds at the end): a run stopped
        before its end is scored as unfinished, over the full cutoff."""
        if self._tracker is None:
            raise RuntimeError("call reset() before current_metrics()")
        return episode_metrics(self._tracker, ended_early=self._ended_early)

    def _require_car(self) -> Car:
        if self.car is None:
            raise RuntimeError("call reset() first: there is no car yet")
        return self.car


def _wheel_anchors(car: Car) -> list[tuple[float, float]]:
    """Each wheel joint's anchor in the hull's own frame."""
    return [tuple(car.hull.GetLocalPoint(wheel.joint.anchorA)) for wheel in car.wheels]


def _start_from_options(options: dict[str, Any] | StartConfig | None) -> StartConfig:
    if options is None:
        return NOMINAL_START
    if isinstance(options, StartConfig):
        return options
    return StartConfig.from_dict(options)


def check_action(action: Any) -> tuple[float, float, float]:
    """Return the action as three floats, or raise ValueError naming the bad component.

    CarRacing itself never checks a continuous action (it clips gas and lets NaN through).
    """
    try:
        values = np.asarray(action, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(
            f"action must be 3 numbers (steer, gas, brake), got {action!r}"
        ) from error
    if values.shape != (3,):
        raise ValueError(
            f"action must have shape (3,) = (steer, gas, brake), got shape {values.shape}"
        )
    steer, gas, brake = float(values[0]), float(values[1]), float(values[2])
    for (name, low, high), value in zip(_ACTION_RANGES, (steer, gas, brake), strict=True):
        if not low <= value <= high:  # also false for NaN
            raise ValueError(
                f"action component '{name}' is {value!r}; it must be a finite number in "
                f"[{low:g}, {high:g}]"
            )
    return steer, gas, brake
