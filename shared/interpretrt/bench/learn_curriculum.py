"""The demonstration curriculum of `interpret bench learn`: a scripted layperson study.

Holds `DemoSpec` (one demonstration to drive: which teacher, from where, with which seed, for how
long), `curriculum(train_seed, seed, count)` and `drive_curriculum(specs, processes)`. It never
trains or evaluates anything.

What a participant of the paper's study did, roughly: drove a lap or two from the start line,
made mistakes (late reactions, an unsteady hand, running wide, drifting onto the grass and coming
back), then demonstrated the parts the agent got wrong from starts of their choosing, often only
a stretch of road. The curriculum mimics that with the imperfect teacher profiles of
`interpretrt.carracing.teachers` (never the expert): the order of profiles is fixed and documented
in `PROFILE_ORDER`, the starts and the teachers' own random choices follow from `seed`. The
first demonstration is always a lap from the nominal start, as a person's first try would be.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from interpretrt.carracing.start import NOMINAL_START, StartConfig

#: The teacher profile of each demonstration, in the order a participant gives them, and why.
PROFILE_ORDER: tuple[tuple[str, str], ...] = (
    ("delayed", "first lap from the start line, reacting late"),
    ("shaky", "a second lap, unsteady on the stick"),
    ("partial", "one stretch of road from a start of their choosing"),
    ("drifter", "a lap with lapses of attention: onto the grass and back"),
    ("fast", "trying to be quick: runs wide in sharp bends"),
    ("corner_cutter", "cutting corners, wheels on the grass"),
    ("partial", "a short stretch, starting near the edge of the road"),
    ("slow", "a cautious lap from a standstill"),
    ("shaky", "another unsteady lap from elsewhere on the track"),
    ("drifter", "another inattentive lap"),
    ("delayed", "a late-reacting lap from a fast start"),
    ("partial", "a stretch starting turned away from the road"),
)
#: Demonstration counts at which both models are trained and rolled out on the nominal start
#: (0: rolled out untrained).
DEFAULT_SIZES = (0, 1, 2, 3, 4, 6, 8, 12)
#: Each demonstration is cut at this many steps (40 s at 25 decisions per second).
DEMO_MAX_STEPS = 1000
_SALT = 0x1EA2


@dataclass(frozen=True, slots=True)
class DemoSpec:
    """One demonstration to drive on the training track."""

    teacher: str
    start: StartConfig
    seed: int
    max_steps: int
    why: str

    def to_dict(self) -> dict[str, Any]:
        return {"teacher": self.teacher, "start": self.start.to_dict(), "seed": self.seed,
                "max_steps": self.max_steps, "why": self.why}


def _start_for(number: int, rng: np.random.Generator) -> StartConfig:
    """The start of demonstration `number` (0-based): nominal first, then person-chosen ones."""
    if number == 0:
        return NOMINAL_START
    fraction = round(float(rng.uniform(0.0, 1.0)), 4) % 1.0
    lateral = round(float(rng.uniform(-0.06, 0.06)), 4)
    heading = round(float(rng.uniform(-0.15, 0.15)), 4)
    speed = round(float(rng.uniform(10.0, 50.0)), 2)
    why = PROFILE_ORDER[number % len(PROFILE_ORDER)][1]
    if "edge of the road" in why:
        lateral = round(float(rng.choice([-1.0, 1.0]) * rng.uniform(0.12, 0.17)), 4)
    if "turned away" in why:
        heading = round(float(rng.choice([-1.0, 1.0]) * rng.uniform(0.4, 0.7)), 4)
    if "standstill" in why:
        speed = 0.0
    if "fast start" in why:
        speed = round(float(rng.uniform(70.0, 90.0)), 2)
    return StartConfig(fraction=fraction, lateral_offset=lateral, heading_offset=heading,
                       speed=speed)


#: A stretch of road (the `partial` rows) when one demonstrator drives every row: 10 s.
STRETCH_STEPS = 250


def curriculum(train_seed: int, seed: int = 0, count: int | None = None,
               max_steps: int = DEMO_MAX_STEPS, demonstrator: str | None = None
               ) -> list[DemoSpec]:
    """The first `count` demonstrations (default: all of `PROFILE_ORDER`) for a training track.

    Profiles repeat in `PROFILE_ORDER` if `count` is larger than the table. With
    `demonstrator` (a teacher's name, e.g. `gamepad`) that one teacher drives every row from the
    row's start, a `partial` row for `STRETCH_STEPS` only: the same study, another person.
    """
    if demonstrator is not None:
        from interpretrt.carracing.teachers import TEACHERS

        if demonstrator not in TEACHERS:
            raise ValueError(f"unknown demonstrator {demonstrator!r}; choose one of "
                             f"{sorted(TEACHERS)}")
    count = len(PROFILE_ORDER) if count is None else count
    if count < 1:
        raise ValueError(f"the curriculum needs at least one demonstration, got count={count}")
    if not 1 <= max_steps <= DEMO_MAX_STEPS:
        raise ValueError(f"max_steps must be in [1, {DEMO_MAX_STEPS}], got {max_steps}")
    rng = np.random.default_rng([int(train_seed), int(seed), _SALT])
    specs = []
    for number in range(count):
        teacher, why = PROFILE_ORDER[number % len(PROFILE_ORDER)]
        start = _start_for(number, rng)
        teacher_seed = int(rng.integers(0, 2**31 - 1))
        steps = max_steps
        if demonstrator is not None:
            steps = min(max_steps, STRETCH_STEPS) if teacher == "partial" else max_steps
            teacher = demonstrator
        specs.append(DemoSpec(teacher, start, teacher_seed, steps, why))
    return specs


def _drive(spec: DemoSpec, track_seed: int) -> Any:
    from interpretrt.carracing.teachers import drive_demonstration

    return drive_demonstration(spec.teacher, track_seed, spec.start, seed=spec.seed,
                               max_steps=spec.max_steps)


def drive_curriculum(specs: Sequence[DemoSpec], track_seed: int, processes: int = 2) -> list[Any]:
    """Drive every spec on `track_seed`; the Demonstrations come back in `specs` order.

    With `processes > 1` the demonstrations are driven in that many spawned worker processes
    (each one is a whole episode, so the pipe costs nothing next to it).
    """
    if processes <= 1 or len(specs) <= 1:
        return [_drive(spec, track_seed) for spec in specs]
    import multiprocessing

    # spawn, not fork: the caller may hold threads (the sandbox's fork-server client).
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=processes, mp_context=context) as pool:
        return list(pool.map(_drive, specs, [track_seed] * len(specs)))
