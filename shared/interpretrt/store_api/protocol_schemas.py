"""The study protocol's API models: what an experimenter sets per study (consent text, questions,
the practice gate, the bonus rule, the debrief) and what a participant sends at each stage.

The defaults are the paper's study (§User Study): a consent form, a background survey (age,
gender, experience with AI algorithms and with driving games or gamepads), a practice gate of 3
laps in a row covering 90 % of the track at an average speed of at least 42 (or 20 attempts),
teaching with at least 4 tests, a final submission with a performance bonus of up to $5 on top
of $15, the System Usability Scale and two perception items on a 7-point scale, a debrief.
"""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import Field, model_validator

from interpretrt.store_api.schema_base import MAX_TEXT_CHARS, Input, Line, Output, Prose

#: Where a participant stands. A study without a protocol starts its participants at `teaching`.
Stage = Literal["consent", "background", "practice", "teaching", "questionnaire", "debrief",
                "done", "withdrawn"]
STAGES: tuple[Stage, ...] = ("consent", "background", "practice", "teaching", "questionnaire",
                             "debrief", "done", "withdrawn")
SurveyForm = Literal["background", "post_study"]
QuestionKind = Literal["choice", "number", "text", "likert"]
#: An answer as typed: a choice's option, a number, a Likert point, free text.
Answer = int | float | str

QUESTION_ID = r"^[a-z][a-z0-9_]{0,39}$"
#: The System Usability Scale's ten items are `sus_1` ... `sus_10` (Brooke 1996).
SUS_ITEMS = tuple(f"sus_{number}" for number in range(1, 11))
MAX_ANSWER_CHARS = 2000


class SurveyQuestion(Input):
    id: str = Field(pattern=QUESTION_ID, description="Stable key of the answer in exports.")
    text: Line = Field(min_length=1, max_length=500)
    kind: QuestionKind
    #: A choice question's options, in the order shown.
    options: list[Line] = Field(default_factory=list, max_length=50)
    #: A number's or a Likert scale's range (a Likert scale's labelled ends are `labels`).
    minimum: float | None = None
    maximum: float | None = None
    #: The two ends of a Likert scale, e.g. ["strongly disagree", "strongly agree"].
    labels: list[Line] = Field(default_factory=list, max_length=2)
    required: bool = True

    @model_validator(mode="after")
    def _consistent(self) -> SurveyQuestion:
        if self.kind == "choice" and len(self.options) < 2:
            raise ValueError(f"question {self.id!r}: a choice needs at least two options")
        if self.kind != "choice" and self.options:
            raise ValueError(f"question {self.id!r}: only a choice question has options")
        if self.kind == "likert" and not _whole_range(self.minimum, self.maximum):
            raise ValueError(f"question {self.id!r}: a Likert scale needs whole-number "
                                 "'minimum' and 'maximum' (e.g. 1 and 7)")
        if self.minimum is not None and self.maximum is not None and self.minimum > self.maximum:
            raise ValueError(f"question {self.id!r}: 'minimum' is above 'maximum'")
        return self


def _whole_range(low: float | None, high: float | None) -> bool:
    return (low is not None and high is not None and low == int(low) and high == int(high)
            and high - low >= 1)


def _likert(id_: str, text: str, points: int, low: str, high: str) -> SurveyQuestion:
    return SurveyQuestion(id=id_, text=text, kind="likert", minimum=1, maximum=points,
                          labels=[low, high])


#: The ten SUS statements in their standard order (odd ones positive, even ones negative).
SUS_STATEMENTS = (
    "I think that I would like to use this system frequently.",
    "I found the system unnecessarily complex.",
    "I thought the system was easy to use.",
    "I think that I would need the support of a technical person to be able to use this system.",
    "I found the various functions in this system were well integrated.",
    "I thought there was too much inconsistency in this system.",
    "I would imagine that most people would learn to use this system very quickly.",
    "I found the system very cumbersome to use.",
    "I felt very confident using the system.",
    "I needed to learn a lot of things before I could get going with this system.",
)


def default_background_questions() -> list[SurveyQuestion]:
    return [
        SurveyQuestion(id="age", text="How old are you?", kind="number", minimum=18,
                       maximum=120),
        SurveyQuestion(id="gender", text="What is your gender?", kind="choice",
                       options=["woman", "man", "non-binary", "prefer to self-describe",
                                "prefer not to say"]),
        SurveyQuestion(id="ai_experience",
                       text="How much experience do you have in developing AI algorithms?",
                       kind="choice", options=["minimal or none", "some", "a lot"]),
        SurveyQuestion(id="driving_games",
                       text="How often do you play driving games or use a gamepad?",
                       kind="choice", options=["never", "rarely", "sometimes", "often"]),
    ]


def default_post_study_questions() -> list[SurveyQuestion]:
    sus = [_likert(item, statement, 5, "strongly disagree", "strongly agree")
           for item, statement in zip(SUS_ITEMS, SUS_STATEMENTS, strict=True)]
    return [
        *sus,
        _likert("perception_seen", "Compared with your own driving, how well do you expect the "
                "agent to drive on the track you taught it on?", 7, "much worse than me",
                "much better than me"),
        _likert("perception_unseen", "Compared with your own driving, how well do you expect "
                "the agent to drive on tracks it has never seen?", 7, "much worse than me",
                "much better than me"),
        SurveyQuestion(id="feedback", text="Is there anything you would like to tell us about "
                       "teaching the agent?", kind="text", required=False),
    ]


DEFAULT_CONSENT = (
    "You are invited to take part in a research study on how people teach an AI agent to drive "
    "a race car in a simulator. You will practise driving with a gamepad, then teach the agent "
    "with demonstrations (and, in one version of the study, typed instructions), and answer "
    "two short questionnaires. It takes about an hour. Your answers and what you teach are "
    "stored under a code, not your name. Taking part is voluntary: you may stop at any time "
    "without giving a reason, and your data will then be marked as withdrawn.")
DEFAULT_DEBRIEF = (
    "Thank you for taking part. The study compares two ways of teaching an agent: from "
    "demonstrations alone, and from demonstrations together with short instructions that shape "
    "the agent's strategy. Your agent was evaluated on the track you taught it on, from "
    "positions you had not seen, and on other tracks; your bonus depends on the first. Please "
    "tell the experimenter that you have finished.")


class PracticeSettings(Input):
    required: bool = True
    #: Share of the lap a pass must cover (the paper: 90 %).
    pass_progress: float = Field(0.9, gt=0.0, le=1.0)
    #: Average speed a pass must reach over what it covered (the paper: 42).
    pass_speed: float = Field(42.0, ge=0.0, le=200.0)
    #: Passes in a row that end the practice (the paper: 3).
    passes_in_row: int = Field(3, ge=1, le=100)
    #: Attempts after which the participant moves on anyway (the paper: 20).
    max_attempts: int = Field(20, ge=1, le=1000)


class BonusSettings(Input):
    """A linear bonus on the submitted agent's average speed from rest at unseen positions."""

    base: float = Field(15.0, ge=0.0, le=100_000.0)
    maximum: float = Field(5.0, ge=0.0, le=100_000.0)
    #: At or below this average speed the bonus is 0; at or above `speed_for_maximum` it is full.
    speed_for_zero: float = Field(20.0, ge=0.0, le=200.0)
    speed_for_maximum: float = Field(70.0, ge=0.0, le=200.0)
    #: Starting positions from rest on the training track (none the participant started from).
    starts: int = Field(5, ge=1, le=100)
    currency: Line = Field("$", max_length=8)

    @model_validator(mode="after")
    def _ordered(self) -> BonusSettings:
        if self.speed_for_maximum <= self.speed_for_zero:
            raise ValueError("'speed_for_maximum' must be above 'speed_for_zero'")
        return self

    def amount(self, average_speed: float) -> float:
        share = (average_speed - self.speed_for_zero) / (self.speed_for_maximum
                                                        - self.speed_for_zero)
        return round(self.maximum * min(1.0, max(0.0, share)), 2)


class ProtocolSettings(Input):
    consent_text: Prose = Field(DEFAULT_CONSENT, min_length=1, max_length=MAX_TEXT_CHARS * 4)
    background_questions: list[SurveyQuestion] = Field(
        default_factory=default_background_questions, max_length=100)
    practice: PracticeSettings = Field(default_factory=PracticeSettings)
    #: Drives shorter than this, or with no input at all, are stored as not used (and say so).
    min_demonstration_steps: int = Field(50, ge=0, le=100_000)
    bonus: BonusSettings = Field(default_factory=BonusSettings)
    #: Evaluation suite run on the submitted agent (`paper` or `quick`).
    evaluation_profile: Literal["paper", "quick"] = "paper"
    #: InterPReT+: after behaviour cloning, an interpret participant's structure is tuned for
    #: speed in the simulator on their track (policy/finetune.py). Off: the paper's conditions.
    finetune: bool = False
    post_study_questions: list[SurveyQuestion] = Field(
        default_factory=default_post_study_questions, max_length=100)
    debrief_text: Prose = Field(DEFAULT_DEBRIEF, min_length=1, max_length=MAX_TEXT_CHARS * 4)

    @model_validator(mode="after")
    def _unique_ids(self) -> ProtocolSettings:
        for name in ("background_questions", "post_study_questions"):
            ids = [question.id for question in getattr(self, name)]
            doubled = sorted({i for i in ids if ids.count(i) > 1})
            if doubled:
                raise ValueError(f"{name}: question ids must be unique, {doubled} repeat")
        return self


# --- what a participant sends ---------------------------------------------------------------


class ConsentAnswer(Input):
    agree: bool


class SurveyAnswers(Input):
    answers: dict[str, Answer | None] = Field(max_length=200)


class PracticeAttemptCreate(Input):
    track_seed: int = Field(ge=0, le=2**31 - 1)
    #: Share of the lap covered, 0-1.
    progress: float = Field(ge=0.0, le=1.0)
    #: Average speed over what was covered.
    average_speed: float = Field(ge=0.0, le=1000.0)
    steps: int = Field(ge=0, le=10_000_000)


class Withdrawal(Input):
    reason: Prose = Field("", max_length=MAX_TEXT_CHARS)


#: What a participant's client may log itself (the store logs its own changes).
ClientEventKind = Literal["drive_started", "drive_stopped", "drive_paused", "drive_resumed",
                          "watch", "page_view"]


class EventCreate(Input):
    kind: ClientEventKind
    detail: dict[str, Any] = Field(default_factory=dict, max_length=50)


# --- what the store shows -------------------------------------------------------------------


class Event(Output):
    id: int
    participant_id: int
    kind: str
    detail: dict[str, Any]
    created_at: datetime


class StageVisit(Output):
    stage: Stage
    entered_at: datetime


class PracticeAttempt(Output):
    id: int
    participant_id: int
    track_seed: int
    progress: float
    average_speed: float
    steps: int
    passed: bool
    created_at: datetime


class PracticeStatus(Output):
    required: bool
    attempts: int
    passes_in_row: int
    passes_needed: int
    max_attempts: int
    pass_progress: float
    pass_speed: float
    #: The gate is met: enough passes in a row, or the attempts ran out.
    done: bool
    last: PracticeAttempt | None


class SurveyResponse(Output):
    id: int
    participant_id: int
    form: SurveyForm
    answers: dict[str, Any]
    #: Derived scores: `sus_sum` (0-40, the paper's), `sus_score` (0-100, the usual) when the ten
    #: SUS items were answered.
    scores: dict[str, float]
    created_at: datetime


class SubmissionView(Output):
    participant_id: int
    policy_id: int
    history_entry_id: int | None
    #: 1-based position of the chosen entry in the participant's history.
    trial: int | None
    nominal_eas: float | None
    submitted_at: datetime
    evaluation_job_id: str | None
    #: Average speed from rest at the unseen positions, and the bonus it earned.
    bonus_eas: float | None
    bonus: float | None
    base_payment: float | None
    evaluated_at: datetime | None


class SubmissionCreate(Input):
    policy_id: int | None = Field(None, ge=1, le=2**31 - 1)
    #: The history entry (trial) to submit; its policy is submitted. Defaults to `policy_id`'s
    #: entry, or the newest trial.
    history_entry_id: int | None = Field(None, ge=1, le=2**31 - 1)


class SubmissionEvaluation(Input):
    job_id: str | None = Field(None, min_length=1, max_length=64)
    bonus_eas: float = Field(ge=0.0, le=1000.0)


class SubmissionEvaluationJob(Input):
    job_id: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_-]+$")


class ProtocolStatus(Output):
    participant_id: int
    condition: str
    #: False for a study run without a protocol (teaching only).
    has_protocol: bool
    stage: Stage
    stages: list[StageVisit]
    withdrawn_at: datetime | None
    settings: ProtocolSettings | None
    practice: PracticeStatus | None
    surveys: list[SurveyForm]
    tested_count: int
    min_tests: int
    submission: SubmissionView | None
