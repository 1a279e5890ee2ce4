"""The EAS metric and the progress tracker, as pure functions."""

from __future__ import annotations

import pytest

from interpretrt.carracing.metric import (
    CUTOFF_S,
    MAX_ADVANCE_PER_STEP,
    NO_PROGRESS_LIMIT_S,
    ProgressTracker,
    effective_average_speed,
    episode_metrics,
)


def test_completed_lap_is_divided_by_its_own_time() -> None:
    assert effective_average_speed(1000, 20.0, True) == pytest.approx(50.0)
    assert effective_average_speed(1000, 40.0, True) == pytest.approx(25.0)


def test_unfinished_run_is_divided_by_the_cutoff() -> None:
    assert CUTOFF_S == 40.0
    assert effective_average_speed(200, 5.0, False) == pytest.approx(5.0)
    assert effective_average_speed(800, 40.0, False) == pytest.approx(20.0)


def test_progress_is_capped_at_one_lap() -> None:
    assert effective_average_speed(1500, 30.0, True) == pytest.approx(1000 / 30)


def test_crashing_early_never_beats_driving_on() -> None:
    # the same run stopped at any earlier time has at most the progress of the run driven on
    progress_at = {t: 25.0 * t for t in range(1, 41)}  # 25 progress per second, unfinished
    full = effective_average_speed(progress_at[40], 40.0, False)
    for t in range(1, 40):
        assert effective_average_speed(progress_at[t], float(t), False) <= full
    # read literally, min(N)/min(t) would have rewarded the crash: 200 in 5 s -> 40
    assert effective_average_speed(200, 5.0, False) < 200 / 5.0


def test_refuses_non_finite() -> None:
    with pytest.raises(ValueError, match="finite"):
        effective_average_speed(float("nan"), 1.0, False)


def drive(tracker: ProgressTracker, tiles: list[int]) -> float:
    return sum(tracker.update(tile) for tile in tiles)


def test_tracker_counts_forward_tiles_once() -> None:
    tracker = ProgressTracker(100, start_tile=0)
    gained = drive(tracker, [1, 2, 3, 2, 1, 2, 3, 4])
    assert tracker.tiles_covered == 4
    assert gained == pytest.approx(40.0)
    assert tracker.progress == pytest.approx(40.0)


def test_tracker_does_not_credit_shortcuts() -> None:
    tracker = ProgressTracker(100, start_tile=0)
    jump = 2 + MAX_ADVANCE_PER_STEP + 5
    drive(tracker, [1, 2, jump, jump + 2, jump + 3])
    # the jump earns nothing; the moves after it are credited from where the car was
    assert tracker.tiles_covered == 2 + 3


def test_tracker_completes_a_lap_from_a_non_zero_start_across_the_seam() -> None:
    tracker = ProgressTracker(50, start_tile=40)
    tiles = [(40 + i) % 50 for i in range(1, 51)]
    drive(tracker, tiles[:-1])
    assert not tracker.completed and tracker.tiles_covered == 49
    drive(tracker, tiles[-1:])
    assert tracker.completed and tracker.progress == pytest.approx(1000.0)


def test_tracker_reverse_driving_earns_nothing() -> None:
    tracker = ProgressTracker(50, start_tile=10)
    assert drive(tracker, [9, 8, 7, 6, 5]) == 0
    assert tracker.tiles_covered == 0
    drive(tracker, [6, 7, 8, 9, 10, 11])
    assert tracker.tiles_covered == 1


def test_tracker_stalls_after_ten_seconds_without_progress() -> None:
    tracker = ProgressTracker(50)
    steps = int(NO_PROGRESS_LIMIT_S * 25)
    drive(tracker, [0] * (steps - 1))
    assert not tracker.stalled
    tracker.update(0)
    assert tracker.stalled


def test_episode_metrics_has_the_contract_keys() -> None:
    tracker = ProgressTracker(100)
    drive(tracker, [1, 2, 3])
    tracker.update(3, off_track=True)
    metrics = episode_metrics(tracker, ended_early=True)
    assert set(metrics) == {
        "eas", "progress", "tiles_covered", "n_tiles", "time_s", "off_track_s",
        "completed", "steps", "ended_early",
    }
    assert metrics["steps"] == 4 and metrics["time_s"] == pytest.approx(0.16)
    assert metrics["off_track_s"] == pytest.approx(0.04)
    assert metrics["eas"] == pytest.approx(30.0 / 40.0)
