"""The effective-average-speed metric and the lap-progress tracker.

Holds `effective_average_speed` (the pure metric of DESIGN.md), `ProgressTracker` (counts forward
progress along the track from any start tile, not gameable by cutting across) and `episode_metrics`
(the `info["metrics"]` dict of the contract). Pure Python: no gymnasium, no Box2D.

EAS = min(progress, 1000) / (time to finish the lap if it was finished, else the full 40 s
cutoff). Progress is on a 1000-per-lap scale. A run that does not finish, including one ended
early as hopeless, is divided by the full cutoff time, so stopping or crashing early can never
score better than driving on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

#: Progress of one full lap.
LAP_PROGRESS = 1000.0
#: Decisions per second and the episode cutoff (1000 decisions = 40 s).
DECISION_HZ = 25
CUTOFF_STEPS = 1000
CUTOFF_S = CUTOFF_STEPS / DECISION_HZ
#: Largest forward move of the nearest tile credited in one decision step. At 150 world units/s a
#: car covers 6 units (1.7 tiles) per step; bigger jumps are shortcuts across the grass.
MAX_ADVANCE_PER_STEP = 3
#: A run whose progress has not grown for this long is ended as hopeless.
NO_PROGRESS_LIMIT_S = 10.0


def effective_average_speed(
    progress: float, time_s: float, completed: bool, cutoff_s: float = CUTOFF_S
) -> float:
    """EAS: progress (1000 per lap, capped at one lap) per second of the scored time.

    A completed lap is divided by its own time (at most the cutoff); any other run by the full
    cutoff, whenever it stopped.

    >>> effective_average_speed(1000, 20.0, True)
    50.0
    >>> effective_average_speed(200, 5.0, False)  # crashed after 5 s: scored over 40 s
    5.0
    """
    if not (math.isfinite(progress) and math.isfinite(time_s)) or cutoff_s <= 0:
        raise ValueError("progress, time_s and cutoff_s must be finite, cutoff_s positive")
    scored = min(max(progress, 0.0), LAP_PROGRESS)
    if completed and time_s > 0:
        return scored / min(time_s, cutoff_s)
    return scored / cutoff_s


@dataclass
class ProgressTracker:
    """Counts tiles driven forward from `start_tile` on a track of `n_tiles` tiles.

    Feed it the nearest tile after every decision step. A forward move of the nearest tile by 1 to
    MAX_ADVANCE_PER_STEP tiles moves the car's position on; a backward move moves it back; a larger
    jump (a shortcut, or a reset of the search) is not credited. Progress counts the furthest
    position reached, so driving back and forth earns nothing twice, and the lap is complete when
    that furthest position is a whole lap ahead of the start.
    """

    n_tiles: int
    start_tile: int = 0
    position: int = 0
    best: int = 0
    last_tile: int = 0
    steps: int = 0
    steps_since_progress: int = 0
    off_track_steps: int = 0

    def __post_init__(self) -> None:
        if self.n_tiles < 2 * MAX_ADVANCE_PER_STEP + 1:
            raise ValueError(f"n_tiles must be at least {2 * MAX_ADVANCE_PER_STEP + 1}")
        self.last_tile = self.start_tile % self.n_tiles

    def update(self, tile: int, off_track: bool = False) -> float:
        """Record one decision step ending at nearest `tile`; return the progress it gained."""
        half = self.n_tiles // 2
        delta = (tile - self.last_tile + half) % self.n_tiles - half
        self.last_tile = tile
        if abs(delta) <= MAX_ADVANCE_PER_STEP:
            self.position += delta
        self.steps += 1
        self.off_track_steps += int(off_track)
        gained = max(0, min(self.position, self.n_tiles) - self.best)
        if gained:
            self.best += gained
            self.steps_since_progress = 0
        else:
            self.steps_since_progress += 1
        return gained * LAP_PROGRESS / self.n_tiles

    @property
    def tiles_covered(self) -> int:
        return self.best

    @property
    def progress(self) -> float:
        return self.best * LAP_PROGRESS / self.n_tiles

    @property
    def completed(self) -> bool:
        return self.best >= self.n_tiles

    @property
    def time_s(self) -> float:
        return self.steps / DECISION_HZ

    @property
    def stalled(self) -> bool:
        """True once progress has not grown for NO_PROGRESS_LIMIT_S."""
        return self.steps_since_progress >= NO_PROGRESS_LIMIT_S * DECISION_HZ

    def average_speed(self) -> float:
        """Progress so far per second so far (the EAS scale); 0 before the first step."""
        return self.progress / self.time_s if self.steps else 0.0

    def state(self) -> dict[str, Any]:
        return {
            "start_tile": self.start_tile,
            "tile": self.last_tile,
            "tiles_covered": self.tiles_covered,
            "n_tiles": self.n_tiles,
            "progress": self.progress,
            "completed": self.completed,
            "steps": self.steps,
            "time_s": self.time_s,
            "off_track_s": self.off_track_steps / DECISION_HZ,
            "steps_since_progress": self.steps_since_progress,
        }


def episode_metrics(tracker: ProgressTracker, ended_early: bool) -> dict[str, Any]:
    """`info["metrics"]`: eas, progress, tiles_covered, n_tiles, time_s, off_track_s, completed,
    steps, ended_early."""
    completed = tracker.completed
    return {
        "eas": effective_average_speed(tracker.progress, tracker.time_s, completed),
        "progress": tracker.progress,
        "tiles_covered": tracker.tiles_covered,
        "n_tiles": tracker.n_tiles,
        "time_s": tracker.time_s,
        "off_track_s": tracker.off_track_steps / DECISION_HZ,
        "completed": completed,
        "steps": tracker.steps,
        "ended_early": ended_early,
    }
