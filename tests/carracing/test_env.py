"""The environment: registration, check_env, determinism, actions, starts, episode end, render."""

from __future__ import annotations

import subprocess
import sys

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import interpretrt.carracing
from interpretrt.carracing.env import StructuredCarRacing
from interpretrt.carracing.metric import CUTOFF_S
from interpretrt.carracing.observation import WHEEL_ANGLE_LIMIT
from interpretrt.carracing.start import StartConfig
from tests.carracing.conftest import TRACK_SEED

COAST = np.array([0.0, 0.0, 0.0], dtype=np.float32)
EPISODE_KEYS = {
    "eas", "progress", "tiles_covered", "n_tiles", "time_s", "off_track_s", "completed", "steps",
    "ended_early",
}


def test_registered_id_makes_the_env() -> None:
    env = gymnasium.make(interpretrt.carracing.ENV_ID)
    assert isinstance(env.unwrapped, StructuredCarRacing)
    env.close()


def test_check_env_passes() -> None:
    env = StructuredCarRacing()
    check_env(env, skip_render_check=True)
    env.close()


def test_module_id_syntax_from_a_bare_interpreter() -> None:
    code = (
        "import sys, gymnasium;"
        "assert 'interpretrt' not in sys.modules;"
        "env = gymnasium.make('interpretrt.carracing:interpret/StructuredCarRacing-v0');"
        "obs, _ = env.reset(seed=1); print(obs['tiles'].shape)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "(8, 7)" in result.stdout


def test_registered_when_gymnasium_is_imported_after_the_package() -> None:
    code = (
        "import sys, interpretrt.carracing;"
        "assert 'gymnasium' not in sys.modules;"
        "import gymnasium;"
        "gymnasium.make('interpret/StructuredCarRacing-v0').reset(seed=0)"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def trajectory(seed: int, start: StartConfig, steps: int = 60) -> list[np.ndarray]:
    env = StructuredCarRacing()
    obs, _ = env.reset(seed=seed, options=start.to_dict())
    rng = np.random.default_rng(0)
    out = [obs["tiles"], obs["indicators"]]
    for _ in range(steps):
        action = np.array([rng.uniform(-0.3, 0.3), rng.uniform(0, 0.5), 0.0], dtype=np.float32)
        obs, reward, *_ = env.step(action)
        out += [obs["tiles"], obs["indicators"], np.array([reward])]
    env.close()
    return out


def test_same_seed_gives_identical_trajectories() -> None:
    start = StartConfig(tile=30, lateral_offset=0.05, speed=35)
    first, second = trajectory(5, start), trajectory(5, start)
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
    other = trajectory(6, start, steps=1)
    assert not np.array_equal(first[0], other[0])


@pytest.mark.parametrize(
    ("action", "message"),
    [
        ([0.0, 0.5], r"shape \(3,\)"),
        (np.zeros((1, 3)), r"shape \(3,\)"),
        ([np.nan, 0.0, 0.0], r"'steer' is nan; .*\[-1, 1\]"),
        ([0.0, 1.5, 0.0], r"'gas' is 1.5; .*\[0, 1\]"),
        ([0.0, 0.0, -0.2], r"'brake' is -0.2; .*\[0, 1\]"),
        ([-1.01, 0.0, 0.0], "'steer'"),
        ("gas", "3 numbers"),
    ],
)
def test_bad_actions_are_refused(env: StructuredCarRacing, action: object, message: str) -> None:
    env.reset(seed=TRACK_SEED)
    with pytest.raises(ValueError, match=message):
        env.step(action)


def test_step_before_reset_is_refused() -> None:
    with pytest.raises(RuntimeError, match="reset"):
        StructuredCarRacing().step(COAST)


@pytest.mark.parametrize(
    ("start", "check"),
    [
        (StartConfig(tile=57), lambda e: e.progress_state()["tile"] == 57),
        (StartConfig(fraction=0.5), lambda e: e.start_tile == e.geometry.n_tiles // 2),
        (StartConfig(tile=57, lateral_offset=-0.15),
         lambda e: abs(e.readouts()["distance_to_centre"] + 0.15) < 1e-6),
        (StartConfig(tile=57, heading_offset=-0.4),
         lambda e: abs(e.readouts()["angle"] + 0.4) < 1e-6),
        (StartConfig(tile=57, speed=75), lambda e: abs(e.car_pose()["speed"] - 75) < 1e-4),
    ],
)
def test_start_configurations_take_effect(env: StructuredCarRacing, start, check) -> None:
    env.reset(seed=TRACK_SEED, options=start.to_dict())
    assert check(env)


def test_start_speed_keeps_without_skidding(env: StructuredCarRacing) -> None:
    env.reset(seed=TRACK_SEED, options=StartConfig(tile=57, speed=60).to_dict())
    for wheel in env.car.wheels:
        assert np.hypot(*wheel.linearVelocity) == pytest.approx(60, rel=1e-6)
    heading = env.car_pose()["angle"]
    obs, *_ = env.step(COAST)
    # nearly no drag and no wheel slip: the speed holds, no slide, no jolt from the wheel joints
    assert obs["indicators"][0] == pytest.approx(0.6, abs=0.01)
    assert abs(obs["indicators"][3]) < 0.01
    assert env.car_pose()["angle"] == pytest.approx(heading, abs=1e-3)


def _hold_steer(env: StructuredCarRacing, steer: float, steps: int = 25) -> tuple[float, float]:
    """(wheel angle in rad, yaw change in rad) after holding `steer` for `steps` decisions."""
    env.reset(seed=TRACK_SEED, options=StartConfig(speed=20).to_dict())
    heading = env.car_pose()["angle"]
    for _ in range(steps):
        env.step(np.array([steer, 0.0, 0.0], dtype=np.float32))
    return env.car.wheels[0].joint.angle, env.car_pose()["angle"] - heading


def test_steer_is_a_wheel_angle_in_radians_that_saturates_at_the_lock(
        env: StructuredCarRacing) -> None:
    # Below the lock the wheels settle at the commanded angle (Box2D: negative = clockwise)
    for steer in (0.1, 0.2, 0.3):
        wheel, _ = _hold_steer(env, steer)
        assert wheel == pytest.approx(-steer, abs=0.005)
    # 0.4 is already full lock: more asks for nothing more (the joint stops at 0.40-0.42 rad)
    wheel_at_lock, turn_at_lock = _hold_steer(env, 0.4)
    results = [_hold_steer(env, steer) for steer in (0.5, 0.7, 1.0)]
    assert wheel_at_lock == pytest.approx(-WHEEL_ANGLE_LIMIT, abs=0.005)
    for wheel, turn in results:
        assert -0.43 < wheel < -WHEEL_ANGLE_LIMIT + 0.005
        assert wheel == results[0][0] and turn == results[0][1]  # 0.5, 0.7 and 1.0: identical
        assert turn == pytest.approx(turn_at_lock, rel=0.06)
    # positive steer is right: the car turns clockwise (its Box2D angle falls), and the mirror
    # command turns it as far the other way
    _, turn_right = _hold_steer(env, 1.0)
    _, turn_left = _hold_steer(env, -1.0)
    assert turn_right < -1.5 and turn_left == pytest.approx(-turn_right, rel=1e-3)


def test_default_start_is_nominal(env: StructuredCarRacing) -> None:
    obs, info = env.reset(seed=TRACK_SEED)
    assert info["start_tile"] == 0
    assert env.car_pose()["speed"] == pytest.approx(40, rel=1e-6)


@pytest.mark.parametrize(
    ("options", "named"),
    [
        ({"tile": 5000}, "'tile' must be in"),
        ({"lateral_offset": 2.0}, "'lateral_offset'"),
        ({"speed": 200}, "'speed'"),
        ({"speed": float("inf")}, "'speed'"),
        ({"heading": 0.1}, "unknown field"),
    ],
)
def test_impossible_starts_are_refused(env: StructuredCarRacing, options, named) -> None:
    with pytest.raises(ValueError, match=named):
        env.reset(seed=TRACK_SEED, options=options)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(COAST)
    env.reset(seed=TRACK_SEED)  # usable again after a good reset
    env.step(COAST)


def test_truncates_with_episode_metrics() -> None:
    env = StructuredCarRacing(max_episode_steps=20)
    env.reset(seed=TRACK_SEED)
    for step in range(20):
        _, _, terminated, truncated, info = env.step(COAST)
        assert not terminated
        assert truncated == (step == 19)
    assert set(info["metrics"]) == EPISODE_KEYS
    episode = info["metrics"]
    assert episode["steps"] == 20 and episode["time_s"] == pytest.approx(0.8)
    assert not episode["completed"] and not episode["ended_early"]
    assert episode["eas"] == pytest.approx(episode["progress"] / CUTOFF_S)
    # coasting at 40 for 0.8 s covers about 32 world units, 9 tiles
    assert 7 <= episode["tiles_covered"] <= 10
    with pytest.raises(RuntimeError, match="ended"):
        env.step(COAST)


def test_progress_counts_from_a_non_zero_start_tile(env: StructuredCarRacing) -> None:
    env.reset(seed=TRACK_SEED, options=StartConfig(tile=100, speed=40).to_dict())
    rewards = [env.step(COAST)[1] for _ in range(10)]
    state = env.progress_state()
    assert state["start_tile"] == 100
    # 10 steps at 40 cover 16 world units, between 4 and 5 tiles
    assert state["tile"] - 100 == state["tiles_covered"] >= 4
    gained = sum(rewards) + 0.1 * len(rewards)
    assert gained == pytest.approx(state["progress"])


def test_a_stopped_car_is_ended_early_and_scored_over_the_cutoff(env: StructuredCarRacing) -> None:
    env.reset(seed=TRACK_SEED, options=StartConfig(speed=0).to_dict())
    terminated = False
    steps = 0
    while not terminated:
        _, _, terminated, truncated, info = env.step(np.array([0, 0, 1], dtype=np.float32))
        steps += 1
        assert not truncated
    episode = info["metrics"]
    assert episode["ended_early"] and steps == 250  # 10 s without progress
    assert episode["eas"] == pytest.approx(episode["progress"] / CUTOFF_S)


def test_leaving_the_playfield_ends_the_run(env: StructuredCarRacing) -> None:
    env.reset(seed=TRACK_SEED, options=StartConfig(speed=150, heading_offset=1.5).to_dict())
    for _ in range(1000):
        _, _, terminated, _, info = env.step(COAST)  # almost no drag, even on grass
        if terminated:
            break
    assert info["metrics"]["ended_early"] and not info["metrics"]["completed"]
    pose = env.car_pose()
    assert max(abs(pose["x"]), abs(pose["y"])) > 2000 / 6


def test_nothing_is_drawn_without_a_render_mode(env: StructuredCarRacing) -> None:
    env.reset(seed=TRACK_SEED)
    for _ in range(5):
        env.step(COAST)
    assert env.surf is None


def test_rgb_array_rendering_still_works() -> None:
    env = StructuredCarRacing(render_mode="rgb_array")
    env.reset(seed=TRACK_SEED)
    env.step(COAST)
    frame = env.render()
    assert frame.shape == (400, 600, 3) and frame.dtype == np.uint8 and frame.std() > 0
    env.close()


@pytest.mark.parametrize(
    ("kwargs", "named"),
    [({"render_mode": "state_pixels"}, "render_mode"), ({"max_episode_steps": 0}, "max_episode")],
)
def test_bad_constructor_arguments(kwargs, named) -> None:
    with pytest.raises(ValueError, match=named):
        StructuredCarRacing(**kwargs)


def test_readouts_average_speed_is_progress_per_second(env: StructuredCarRacing) -> None:
    env.reset(seed=TRACK_SEED)
    assert env.readouts()["average_speed"] == 0.0
    for _ in range(25):
        env.step(COAST)
    state = env.progress_state()
    assert env.readouts()["average_speed"] == pytest.approx(state["progress"] / 1.0)
    assert env.current_metrics()["steps"] == 25


def test_gymnasiums_episode_statistics_wrapper_runs_beside_our_metrics() -> None:
    # RecordEpisodeStatistics is the first wrapper SB3 and CleanRL users add; it raises when
    # info["episode"] is already taken at the end of an episode.
    env = gymnasium.wrappers.RecordEpisodeStatistics(gymnasium.make(interpretrt.carracing.ENV_ID))
    env.unwrapped.max_episode_steps = 60  # type: ignore[attr-defined]
    env.reset(seed=0)
    steps, done, info = 0, False, {}
    while not done:
        _, _, terminated, truncated, info = env.step(COAST)
        steps, done = steps + 1, terminated or truncated
    assert steps == 60
    assert set(info["episode"]) == {"r", "l", "t"} and info["episode"]["l"] == 60
    assert set(info["metrics"]) == EPISODE_KEYS and info["metrics"]["steps"] == 60
    env.close()


def test_the_registered_spec_knows_the_1000_step_cutoff() -> None:
    assert gymnasium.spec(interpretrt.carracing.ENV_ID).max_episode_steps == 1000
