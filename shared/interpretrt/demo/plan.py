"""What the scripted teachers do in each round of the demo: instructions and demonstrations.

The teachers stand in for the study's laypeople: imperfect drivers (shaky hands, slow reactions,
a driver who only shows one stretch of the track) who also say in a few words what they mean.
Both participants of the demo get the same demonstrations (same teachers, same seeds), so the
comparison between the conditions is only about the instructions and the policy's form.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from interpretrt.carracing.start import NOMINAL_START, StartConfig


@dataclass(frozen=True)
class Demo:
    teacher: str
    start: StartConfig = NOMINAL_START
    seed: int = 0
    max_steps: int = 1000


@dataclass(frozen=True)
class Round:
    """One pass of the loop: say, show, then train and test."""

    instructions: tuple[str, ...] = ()
    #: Instructions (by text) to move to "not used" before training.
    set_aside: tuple[str, ...] = ()
    demos: tuple[Demo, ...] = field(default_factory=tuple)


ROUNDS: tuple[Round, ...] = (
    Round(instructions=("stay in the middle of the road", "slow down before sharp turns"),
          demos=(Demo("shaky", seed=1), Demo("delayed", StartConfig(tile=40, speed=20.0),
                                             seed=2, max_steps=600))),
    Round(instructions=("go faster on the straight parts",),
          demos=(Demo("partial", StartConfig(fraction=0.5, speed=0.0), seed=3),)),
    Round(instructions=("steer back to the centre when you drift to the side",),
          set_aside=("go faster on the straight parts",),
          demos=(Demo("expert", StartConfig(tile=80, lateral_offset=0.1, speed=30.0), seed=4,
                      max_steps=500),)),
)

#: Where each participant tests their final agent (the study asked for at least four tests).
TEST_STARTS: tuple[StartConfig, ...] = (
    StartConfig(tile=20, speed=0.0), StartConfig(fraction=0.3, speed=30.0),
    StartConfig(fraction=0.6, lateral_offset=0.1, speed=20.0), StartConfig(fraction=0.85),
)
