"""The evaluation suite's conditions, generated reproducibly from a training-track seed.

Holds `SuiteProfile` (how many runs each condition has), the two named profiles (`quick`,
`paper`), `RunSpec` (one rollout to make) and `suite_runs(train_seed, profile)`. Generation is
pure: it never builds a track or imports the physics engine, so the same seed gives the same runs
on every machine, and a worker process can rebuild its share from the specs alone.

The paper's robustness table has 10 unseen tracks x 47 starts + 46 edge-case starts + 2 noise
levels = 518 runs per policy; the nominal run (training track, start line, speed 40, no noise) is
reported separately there, and here it is one more condition, so the `paper` profile has 519 runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from interpretrt.carracing.start import NOMINAL_START, StartConfig

#: Condition names, in the order the suite runs and reports them.
CONDITIONS = ("nominal", "unseen", "edge", "noise_low", "noise_high")
#: Action-noise level of each noisy condition (levels of `interpretrt.carracing.noise`).
NOISE_LEVELS = {"noise_low": "low", "noise_high": "high"}
#: Track seeds are drawn below this bound (Gymnasium seeds are non-negative integers).
TRACK_SEED_LIMIT = 2**31 - 1
#: The paper's cutoff: 1000 steps of 1/50 s = 40 s of simulated time.
MAX_STEPS = 1000

# Salts keep the random streams of the conditions apart: adding a track to `unseen` must not move
# the edge-case starts.
_SALT_UNSEEN_TRACKS = 0x7E5EED
_SALT_UNSEEN_STARTS = 0x57A27
_SALT_EDGE = 0xED6E


@dataclass(frozen=True, slots=True)
class SuiteProfile:
    """How big each condition is.

    Attributes:
        name: the profile's name, reported with the results.
        unseen_tracks: how many unseen tracks (the paper: 10).
        starts_per_track: start configurations on each unseen track (the paper: 47).
        edge_starts: edge-case starts on the training track (the paper: 46).
        noise_runs: runs per noise level, each with its own noise stream (the paper: 1).
        max_steps: the cutoff of each run, in steps of 1/50 s (the paper: 1000).
    """

    name: str
    unseen_tracks: int = 10
    starts_per_track: int = 47
    edge_starts: int = 46
    noise_runs: int = 1
    max_steps: int = MAX_STEPS

    def __post_init__(self) -> None:
        for name in ("unseen_tracks", "starts_per_track", "edge_starts", "noise_runs"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 0:
                raise ValueError(
                    f"SuiteProfile: '{name}' must be a non-negative int, got {value!r}"
                )
        if not isinstance(self.max_steps, int) or not 1 <= self.max_steps <= MAX_STEPS:
            raise ValueError(
                f"SuiteProfile: 'max_steps' must be an int in [1, {MAX_STEPS}], "
                f"got {self.max_steps!r}"
            )

    def sizes(self) -> dict[str, int]:
        """Runs per condition."""
        return {
            "nominal": 1,
            "unseen": self.unseen_tracks * self.starts_per_track,
            "edge": self.edge_starts,
            "noise_low": self.noise_runs,
            "noise_high": self.noise_runs,
        }


PROFILES: dict[str, SuiteProfile] = {
    "paper": SuiteProfile(name="paper"),
    # A handful per condition with the full cutoff: enough to see every condition work.
    "quick": SuiteProfile(name="quick", unseen_tracks=2, starts_per_track=2, edge_starts=3),
}


def get_profile(name: str) -> SuiteProfile:
    """The named profile; `ValueError` naming the allowed names otherwise."""
    try:
        return PROFILES[name]
    except KeyError:
        raise ValueError(
            f"unknown suite profile {name!r}; choose one of {sorted(PROFILES)}"
        ) from None


@dataclass(frozen=True, slots=True)
class RunSpec:
    """One rollout of the suite (or any batch of rollouts).

    Attributes:
        condition: the condition it belongs to (one of `CONDITIONS`, or any label).
        track_seed: the track's seed.
        start: where and how the car starts.
        noise: action-noise level (`"low"`, `"high"`) or None.
        noise_seed: seed of the noise stream (ignored without noise).
        max_steps: the run's cutoff in steps.
        index: the run's position in its batch (results come back in this order).
    """

    condition: str
    track_seed: int
    start: StartConfig = field(default=NOMINAL_START)
    noise: str | None = None
    noise_seed: int = 0
    max_steps: int = MAX_STEPS
    index: int = 0

    def to_dict(self) -> dict[str, Any]:
        return {
            "condition": self.condition,
            "track_seed": self.track_seed,
            "start": self.start.to_dict(),
            "noise": self.noise,
            "noise_seed": self.noise_seed,
            "max_steps": self.max_steps,
            "index": self.index,
        }


def check_track_seed(seed: object, name: str = "track_seed") -> int:
    """The seed as an int, or `ValueError` naming the field and the allowed range."""
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ValueError(f"'{name}' must be an integer in [0, {TRACK_SEED_LIMIT}], got {seed!r}")
    if not 0 <= int(seed) <= TRACK_SEED_LIMIT:
        raise ValueError(f"'{name}' must be an integer in [0, {TRACK_SEED_LIMIT}], got {seed!r}")
    return int(seed)


def unseen_track_seeds(train_seed: int, count: int) -> list[int]:
    """`count` distinct track seeds, none equal to the training track's."""
    rng = np.random.default_rng([train_seed, _SALT_UNSEEN_TRACKS])
    seeds: list[int] = []
    while len(seeds) < count:
        seed = int(rng.integers(0, TRACK_SEED_LIMIT))
        if seed != train_seed and seed not in seeds:
            seeds.append(seed)
    return seeds


def unseen_starts(train_seed: int, track_number: int, count: int) -> list[StartConfig]:
    """Starts on one unseen track: the nominal start first, then varied speed, heading, position.

    The variations stay on the road and within what a decent driver recovers from: anywhere on
    the lap, up to 0.12 from the centre, up to 0.35 rad off the road direction, speed 0-80.
    """
    rng = np.random.default_rng([train_seed, _SALT_UNSEEN_STARTS, track_number])
    starts = [NOMINAL_START] if count else []
    for _ in range(count - 1):
        starts.append(
            StartConfig(
                fraction=round(float(rng.uniform(0.0, 1.0)), 4) % 1.0,
                lateral_offset=round(float(rng.uniform(-0.12, 0.12)), 4),
                heading_offset=round(float(rng.uniform(-0.35, 0.35)), 4),
                speed=round(float(rng.uniform(0.0, 80.0)), 2),
            )
        )
    return starts


# The edge cases cycle through these kinds so that even a short profile has one of each: near the
# road's edge, turned well away from the road, fast, standing still, and all of it at once.
_EDGE_KINDS = ("edge_of_road", "turned", "fast", "standstill", "combined")


def edge_starts(train_seed: int, count: int) -> list[StartConfig]:
    """Edge-case starts on the training track, cycling through `_EDGE_KINDS`."""
    rng = np.random.default_rng([train_seed, _SALT_EDGE])
    return [_edge_start(_EDGE_KINDS[i % len(_EDGE_KINDS)], rng) for i in range(count)]


def _edge_start(kind: str, rng: np.random.Generator) -> StartConfig:
    side = 1.0 if rng.uniform() < 0.5 else -1.0
    fraction = round(float(rng.uniform(0.0, 1.0)), 4) % 1.0
    lateral = round(float(rng.uniform(-0.08, 0.08)), 4)
    heading = round(float(rng.uniform(-0.15, 0.15)), 4)
    speed = round(float(rng.uniform(20.0, 60.0)), 2)
    if kind in ("edge_of_road", "combined"):
        lateral = side * round(float(rng.uniform(0.13, 0.19)), 4)
    if kind in ("turned", "combined"):
        # Turned towards the nearer edge when both apply: the hardest recovery.
        heading = side * round(float(rng.uniform(0.45, 0.9)), 4)
    if kind in ("fast", "combined"):
        speed = round(float(rng.uniform(75.0, 100.0)), 2)
    if kind == "standstill":
        speed = 0.0
    return StartConfig(
        fraction=fraction, lateral_offset=lateral, heading_offset=heading, speed=speed
    )


def suite_runs(train_seed: int, profile: SuiteProfile | str = "paper") -> list[RunSpec]:
    """Every run of the suite for the training track `train_seed`, in condition order."""
    train_seed = check_track_seed(train_seed, "train_seed")
    if isinstance(profile, str):
        profile = get_profile(profile)
    steps = profile.max_steps
    runs = [RunSpec("nominal", train_seed, NOMINAL_START, max_steps=steps)]
    for number, seed in enumerate(unseen_track_seeds(train_seed, profile.unseen_tracks)):
        for start in unseen_starts(train_seed, number, profile.starts_per_track):
            runs.append(RunSpec("unseen", seed, start, max_steps=steps))
    for start in edge_starts(train_seed, profile.edge_starts):
        runs.append(RunSpec("edge", train_seed, start, max_steps=steps))
    for condition, level in NOISE_LEVELS.items():
        for k in range(profile.noise_runs):
            runs.append(
                RunSpec(condition, train_seed, NOMINAL_START, noise=level, noise_seed=k,
                        max_steps=steps)
            )
    return [_with_index(run, i) for i, run in enumerate(runs)]


def _with_index(run: RunSpec, index: int) -> RunSpec:
    return RunSpec(run.condition, run.track_seed, run.start, run.noise, run.noise_seed,
                   run.max_steps, index)
