"""Survey answers of a simulated participant, typed per the study's own question list.

The background answers come from the profile. The post-study answers come from what this person
experienced, seen through their disposition, with noise:
- SUS: one latent "how usable did it feel" in [0, 1], from their ease with software, how well
  their agent drove in the tests they watched, and how many of their jobs failed; each of the ten
  items reads it through the item's polarity (odd items positive, even ones negative) plus noise.
- perception: the agent's test drives against their own practice driving, shifted by how
  generous they are; "on other tracks" is the same judgement, less sure.
Nothing here looks at the condition: a difference between the conditions in these answers can
only come from a difference in the agents the participants trained.

Questions the profile does not know (a study may configure its own) get a typed answer anyway:
a choice from the options, a number in range, the scale's middle, an empty optional text.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from interpretrt.study_simulation.profiles import Profile

FEEDBACK = {
    "good": ("It was fun to see the car get better.", "The agent drove better than I did.",
             "Easy once I understood what the buttons did."),
    "bad": ("The car kept running wide in the corners.", "Hard to control with the gamepad.",
            "I was not sure why the agent got worse after training."),
}


@dataclass
class Experience:
    """What the participant saw of their own driving and of their agent's."""

    #: Average speeds of their practice laps.
    practice_speeds: list[float] = field(default_factory=list)
    #: Average speeds of the test drives they watched (after training and from their starts).
    agent_speeds: list[float] = field(default_factory=list)
    failed_jobs: int = 0

    def own_speed(self) -> float:
        return max(self.practice_speeds) if self.practice_speeds else 40.0

    def agent_speed(self) -> float:
        return float(np.mean(self.agent_speeds)) if self.agent_speeds else 0.0


def _likert(value: float, low: int, high: int) -> int:
    return int(np.clip(round(value), low, high))


def _fallback(question: dict[str, Any], rng: np.random.Generator) -> Any:
    kind = question["kind"]
    low, high = question.get("minimum"), question.get("maximum")
    if kind == "choice":
        return str(rng.choice(question["options"]))
    if kind == "likert":
        if low is None or high is None:  # the survey schema gives every likert its range
            raise ValueError(f"likert question {question.get('id')!r} has no range")
        return _likert((low + high) / 2 + rng.normal(0, 0.8), int(low), int(high))
    if kind == "number":
        low = 0.0 if low is None else float(low)
        high = low + 100.0 if high is None else float(high)
        return int(rng.integers(int(np.ceil(low)), int(np.floor(high)) + 1))
    return "" if not question.get("required", True) else "no comment"


def _valid(question: dict[str, Any], value: Any) -> bool:
    kind = question["kind"]
    if kind == "choice":
        return value in question["options"]
    if kind in ("number", "likert"):
        low, high = question.get("minimum"), question.get("maximum")
        return (low is None or value >= low) and (high is None or value <= high)
    return isinstance(value, str)


def answer(questions: list[dict[str, Any]], known: dict[str, Any],
           rng: np.random.Generator) -> dict[str, Any]:
    """Every question answered: the profile's answer where it fits the question, else a
    typed fallback. Optional questions the profile left as None stay unanswered."""
    answers: dict[str, Any] = {}
    for question in questions:
        value = known.get(question["id"], ...)
        if value is None and not question.get("required", True):
            answers[question["id"]] = None
        elif value is not ... and value is not None and _valid(question, value):
            answers[question["id"]] = value
        else:
            answers[question["id"]] = _fallback(question, rng)
    return answers


def background_answers(profile: Profile, questions: list[dict[str, Any]]) -> dict[str, Any]:
    rng = np.random.default_rng([profile.seed, 1])
    b = profile.background
    return answer(questions, {"age": b.age, "gender": b.gender,
                              "ai_experience": b.ai_experience,
                              "driving_games": b.driving_games}, rng)


def _usability(profile: Profile, experience: Experience, rng: np.random.Generator) -> float:
    satisfaction = float(np.clip((experience.agent_speed() - 40.0) / 25.0, -1.0, 1.0))
    latent = (0.62 + 0.15 * profile.disposition.tech_affinity + 0.12 * satisfaction
              - 0.05 * experience.failed_jobs + rng.normal(0.0, 0.05))
    return float(np.clip(latent, 0.05, 0.95))


def post_study_answers(profile: Profile, questions: list[dict[str, Any]],
                       experience: Experience) -> dict[str, Any]:
    rng = np.random.default_rng([profile.seed, 2])
    noise = profile.disposition.answer_noise
    usable = _usability(profile, experience, rng)
    known: dict[str, Any] = {}
    for number in range(1, 11):
        reading = 1 + 4 * usable if number % 2 == 1 else 5 - 4 * usable
        known[f"sus_{number}"] = _likert(reading + rng.normal(0.0, noise), 1, 5)
    better = experience.agent_speed() - experience.own_speed()
    generous = profile.disposition.optimism
    known["perception_seen"] = _likert(4 + better / 8 + generous + rng.normal(0, noise), 1, 7)
    known["perception_unseen"] = _likert(3.7 + better / 12 + 0.8 * generous
                                         + rng.normal(0, 1.5 * noise), 1, 7)
    mood = "good" if better > 0 else "bad"
    known["feedback"] = (str(rng.choice(FEEDBACK[mood])) if rng.random() < 0.6 else None)
    return answer(questions, known, rng)
