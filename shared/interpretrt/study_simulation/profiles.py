"""Who the simulated participants are: a driving skill, a background, a disposition, a plan.

`make_profiles(n, seed, quick)` gives n profiles, each a pure function of `(seed, index)` (so the
first four of a 34-person study are the four of a 4-person one). A profile knows nothing of the
condition: the server assigns that when the participant is enrolled, and the same person would
teach the same way in either (only typing instructions is the InterPReT condition's). Nothing in
a profile leans towards either condition, so whatever the analysis finds comes from the system.

Archetypes (a mix of the laypeople the paper describes: careful, over-confident, unsteady,
distracted, and those who could not finish a lap and showed one stretch at a time) set the ranges
the skill is drawn from; everything inside a range is drawn per person.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from interpretrt.study_simulation.driver import DrivingSkill
from interpretrt.study_simulation.instructions import LINE, POOL, SPEED

SubmitChoice = Literal["best", "latest"]
_SALT = 0x51A7


@dataclass(frozen=True)
class Archetype:
    name: str
    weight: float
    max_speed: tuple[float, float]
    aggression: tuple[float, float]
    steer_noise: tuple[float, float]
    reaction_steps: tuple[int, int]
    lapse_every_s: tuple[float, float]
    practice_gain: tuple[float, float]
    #: Demonstrations are stretches of this many steps at most (0: whole laps).
    segment_steps: tuple[int, int] = (0, 0)
    #: The instruction group that comes to this person's mind first.
    first_thought: tuple[str, ...] = POOL


ARCHETYPES: tuple[Archetype, ...] = (
    Archetype("careful", 0.2, (0.5, 0.7), (0.75, 0.95), (0.01, 0.03), (0, 1), (0, 0),
              (0.05, 0.12), first_thought=SPEED[:4]),
    Archetype("confident", 0.2, (0.85, 1.0), (1.15, 1.4), (0.02, 0.04), (0, 1), (0, 0),
              (0.03, 0.08), first_thought=SPEED[4:]),
    Archetype("gamer", 0.15, (0.8, 1.0), (0.95, 1.15), (0.005, 0.02), (0, 1), (0, 0),
              (0.02, 0.05), first_thought=LINE[4:]),
    Archetype("unsteady", 0.2, (0.6, 0.8), (0.85, 1.05), (0.04, 0.07), (1, 2), (0, 0),
              (0.05, 0.12), first_thought=LINE[:4]),
    Archetype("distracted", 0.1, (0.65, 0.9), (0.9, 1.2), (0.02, 0.04), (0, 1), (5.0, 10.0),
              (0.03, 0.08), first_thought=LINE),
    Archetype("segments", 0.15, (0.55, 0.85), (1.0, 1.3), (0.04, 0.07), (1, 2), (0, 0),
              (0.03, 0.08), segment_steps=(150, 350), first_thought=POOL),
)


@dataclass(frozen=True)
class Background:
    age: int
    gender: str
    ai_experience: str
    driving_games: str


@dataclass(frozen=True)
class Disposition:
    """How the person tends to answer questionnaires, independent of the system they used."""

    #: -1..1: at ease with new software (raises every SUS item's positive reading).
    tech_affinity: float
    #: -1..1: how generously they judge the agent against themselves.
    optimism: float
    #: Standard deviation of their answers around what they think (Likert points).
    answer_noise: float


@dataclass(frozen=True)
class TeachingPlan:
    trials: int
    #: Demonstrations given before each trial's train-and-test (one entry per trial).
    demos_per_trial: tuple[int, ...]
    #: New instructions typed before each trial (InterPReT condition only).
    instructions_per_trial: tuple[int, ...]
    #: The trial (0-based) before which one earlier instruction is moved to "not used", if any.
    set_aside_before: int | None
    #: Test drives from a start of their own after each trial (the train-and-test's nominal
    #: drive counts as one test too; more are added at the end up to the study's minimum).
    tests_per_trial: int
    #: Step limit of a demonstration: a stretch of road for a segment driver, else a lap.
    demo_steps: int
    #: Which trial to submit: the one with the best nominal average speed, or the latest.
    submit: SubmitChoice
    #: A drive that spent more than this many seconds off the road is discarded (0: keep all).
    discard_off_track_s: float


@dataclass(frozen=True)
class Profile:
    index: int
    label: str
    seed: int
    archetype: str
    skill: DrivingSkill
    background: Background
    disposition: Disposition
    plan: TeachingPlan
    #: This person's own instructions, in the order they would type them.
    instructions: tuple[str, ...]
    #: Declines the consent form (and so is withdrawn before anything else).
    declines: bool = False


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    low, high = bounds
    return float(low if high <= low else rng.uniform(low, high))


def _integer(rng: np.random.Generator, bounds: tuple[int, int]) -> int:
    return int(rng.integers(bounds[0], bounds[1] + 1))


def _background(rng: np.random.Generator, archetype: Archetype) -> Background:
    gender = str(rng.choice(["woman", "man", "non-binary", "prefer not to say"],
                            p=[0.54, 0.42, 0.02, 0.02]))
    ai = str(rng.choice(["minimal or none", "some", "a lot"], p=[0.85, 0.12, 0.03]))
    games = (["sometimes", "often"] if archetype.name == "gamer"
             else ["never", "rarely", "sometimes", "often"])
    weights = [0.4, 0.6] if archetype.name == "gamer" else [0.3, 0.35, 0.25, 0.1]
    return Background(age=int(rng.integers(18, 45)), gender=gender, ai_experience=ai,
                      driving_games=str(rng.choice(games, p=weights)))


def _instructions(rng: np.random.Generator, archetype: Archetype) -> tuple[str, ...]:
    first = str(rng.choice(list(archetype.first_thought)))
    rest = [text for text in POOL if text != first]
    count = int(rng.integers(2, 6))
    picked = [str(text) for text in rng.choice(rest, size=count - 1, replace=False)]
    return (first, *picked)


def _plan(rng: np.random.Generator, archetype: Archetype, quick: bool,
          n_instructions: int) -> TeachingPlan:
    trials = int(rng.integers(1, 3)) if quick else int(rng.integers(2, 5))
    segments = archetype.segment_steps[1] > 0
    first_demos = int(rng.integers(2, 4)) if segments else int(rng.integers(1, 3))
    later = [int(rng.integers(1, 3 if segments else 2) + (1 if segments else 0))
             for _ in range(trials - 1)]
    if quick:
        first_demos, later = min(first_demos, 2), [min(d, 1) for d in later]
    new = [min(n_instructions, int(rng.integers(1, 4)))]
    for _ in range(trials - 1):
        new.append(int(rng.integers(0, 2)) if sum(new) < n_instructions else 0)
    set_aside = int(rng.integers(1, trials)) if trials > 1 and rng.random() < 0.3 else None
    return TeachingPlan(
        trials=trials, demos_per_trial=(first_demos, *later), instructions_per_trial=tuple(new),
        set_aside_before=set_aside, tests_per_trial=int(rng.integers(0, 2)) if quick else
        int(rng.integers(1, 3)),
        demo_steps=_integer(rng, archetype.segment_steps) if segments else 1000,
        submit="best" if rng.random() < 0.5 else "latest",
        discard_off_track_s=float(rng.choice([0.0, 4.0, 8.0], p=[0.6, 0.2, 0.2])))


def _archetype(rng: np.random.Generator) -> Archetype:
    weights = np.array([a.weight for a in ARCHETYPES])
    return ARCHETYPES[int(rng.choice(len(ARCHETYPES), p=weights / weights.sum()))]


def make_profile(index: int, seed: int, quick: bool = False, declines: bool = False) -> Profile:
    """The participant at `index` of a simulated study with `seed` (pure: same in, same out)."""
    rng = np.random.default_rng([_SALT, seed, index, int(declines)])
    archetype = _archetype(rng)
    skill = DrivingSkill(
        max_speed=_uniform(rng, archetype.max_speed),
        aggression=_uniform(rng, archetype.aggression),
        steer_noise=_uniform(rng, archetype.steer_noise),
        reaction_steps=_integer(rng, archetype.reaction_steps),
        lapse_every_s=_uniform(rng, archetype.lapse_every_s),
        practice_gain=_uniform(rng, archetype.practice_gain))
    background = _background(rng, archetype)
    affinity = 0.3 if background.driving_games == "often" else 0.0
    disposition = Disposition(
        tech_affinity=float(np.clip(rng.normal(0.1 + affinity, 0.4), -1.0, 1.0)),
        optimism=float(np.clip(rng.normal(0.0, 0.4), -1.0, 1.0)),
        answer_noise=float(rng.uniform(0.4, 0.9)))
    instructions = _instructions(rng, archetype)
    prefix = "D" if declines else "S"
    return Profile(index=index, label=f"{prefix}{index + 1:02d}-{archetype.name}",
                   seed=int(rng.integers(0, 2**31 - 1)), archetype=archetype.name, skill=skill,
                   background=background, disposition=disposition,
                   plan=_plan(rng, archetype, quick, len(instructions)),
                   instructions=instructions, declines=declines)


def make_profiles(n: int, seed: int, quick: bool = False, decliners: int = 0) -> list[Profile]:
    """`n` participants who take part, then `decliners` who decline the consent form."""
    return ([make_profile(i, seed, quick) for i in range(n)]
            + [make_profile(n + i, seed, quick, declines=True) for i in range(decliners)])
