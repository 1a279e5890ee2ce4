"""The study protocol's rules, kept in the store so that every client obeys the same ones.

A participant is in exactly one stage (`participants.stage`); each change is written with an
event of kind `stage` in the same transaction, so the event log holds every stage's time.
Teaching routes call `require_teaching`: after the submission (or before the practice is passed)
they are refused with a 409 that says which stage the participant is in.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from sqlalchemy import select
from sqlalchemy.orm import Session

from interpretrt.input_rules import check_plain_text
from interpretrt.store.models import (
    EventRow,
    ParticipantRow,
    PracticeAttemptRow,
    StudyRow,
    utcnow,
)
from interpretrt.store_api import protocol_schemas as p
from interpretrt.store_api.errors import Conflict, InvalidInput

#: What each stage is, in words, for refusals ("... while you are <doing this>").
STAGE_WORDS: dict[str, str] = {
    "consent": "has not agreed to the consent form yet",
    "background": "is answering the background survey",
    "practice": "is still practising driving",
    "teaching": "is teaching the agent",
    "questionnaire": "has submitted their agent and is answering the questionnaire",
    "debrief": "has submitted their agent and finished the questionnaire",
    "done": "has finished the study",
    "withdrawn": "has withdrawn from the study",
}


def study_protocol(study: StudyRow | None) -> p.ProtocolSettings | None:
    if study is None or study.protocol is None:
        return None
    return p.ProtocolSettings.model_validate(study.protocol)


def first_stage(protocol: p.ProtocolSettings | None) -> p.Stage:
    return "consent" if protocol is not None else "teaching"


def log_event(session: Session, participant_id: int, kind: str, **detail: Any) -> EventRow:
    row = EventRow(participant_id=participant_id, kind=kind, detail=detail, created_at=utcnow())
    session.add(row)
    return row


def enter_stage(session: Session, participant: ParticipantRow, stage: p.Stage,
                **detail: Any) -> None:
    """Move the participant to `stage` and log it (a move to where they are is a no-op)."""
    if participant.stage == stage:
        return
    log_event(session, participant.id, "stage", **{"from": participant.stage, "to": stage},
              **detail)
    participant.stage = stage
    participant.stage_entered_at = utcnow()


def require_stage(participant: ParticipantRow, allowed: Sequence[str], action: str) -> None:
    if participant.stage in allowed:
        return
    raise Conflict(f"participant {participant.id} {STAGE_WORDS[participant.stage]}: {action} "
                   f"is possible only while {_stage_list(allowed)}", code="wrong_stage",
                   details={"stage": participant.stage, "allowed": list(allowed)})


def require_teaching(participant: ParticipantRow, action: str) -> None:
    """Refuse a teaching act outside the teaching stage (after the submission above all)."""
    if participant.stage == "teaching":
        return
    code = "teaching_closed" if participant.stage in ("questionnaire", "debrief", "done") \
        else "wrong_stage"
    raise Conflict(f"participant {participant.id} {STAGE_WORDS[participant.stage]}: {action} "
                   "is possible only while teaching the agent", code=code,
                   details={"stage": participant.stage, "allowed": ["teaching"]})


def _stage_list(stages: Sequence[str]) -> str:
    return " or ".join(f"in the {stage} stage" for stage in stages)


def stage_after_background(protocol: p.ProtocolSettings) -> p.Stage:
    return "practice" if protocol.practice.required else "teaching"


# --- survey answers -------------------------------------------------------------------------


def check_answers(questions: Sequence[p.SurveyQuestion],
                  answers: dict[str, p.Answer | None]) -> dict[str, p.Answer | None]:
    """The answers, typed as their questions say, or `InvalidInput` naming the question."""
    known = {question.id: question for question in questions}
    unknown = sorted(set(answers) - set(known))
    if unknown:
        raise InvalidInput(f"no question has the id {unknown[0]!r}; this survey asks "
                           f"{sorted(known)}", code="unknown_question",
                           details={"field": unknown[0]})
    checked: dict[str, p.Answer | None] = {}
    for question in questions:
        value = answers.get(question.id)
        if value is None or (isinstance(value, str) and not value.strip()):
            if question.required:
                raise InvalidInput(f"please answer {question.text!r}", code="missing_answer",
                                   details={"field": question.id})
            checked[question.id] = None
            continue
        checked[question.id] = _typed(question, value)
    return checked


def _typed(question: p.SurveyQuestion, value: p.Answer) -> p.Answer:
    where = {"field": question.id}
    if question.kind == "choice":
        if not isinstance(value, str) or value not in question.options:
            raise InvalidInput(f"{question.text!r}: choose one of {question.options}",
                               code="invalid_answer", details=where)
        return value
    if question.kind == "text":
        if not isinstance(value, str) or len(value) > p.MAX_ANSWER_CHARS:
            raise InvalidInput(f"{question.text!r}: send text of at most {p.MAX_ANSWER_CHARS} "
                               "characters", code="invalid_answer", details=where)
        try:
            return check_plain_text(value.strip(), multiline=True)
        except ValueError as error:
            raise InvalidInput(f"{question.text!r}: {error}", code="invalid_answer",
                               details=where) from None
    number = _number(value)
    if number is None or (question.kind == "likert" and number != int(number)):
        kind = "a whole number" if question.kind == "likert" else "a number"
        raise InvalidInput(f"{question.text!r}: send {kind}", code="invalid_answer",
                           details=where)
    low, high = question.minimum, question.maximum
    if (low is not None and number < low) or (high is not None and number > high):
        raise InvalidInput(f"{question.text!r}: send a number from {_plain(low)} to "
                           f"{_plain(high)}", code="invalid_answer", details=where)
    return int(number) if question.kind == "likert" or number == int(number) else number


def _number(value: p.Answer) -> float | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, int | float):
        return float(value) if math.isfinite(value) else None
    try:
        number = float(value.strip())
    except ValueError:
        return None
    return number if math.isfinite(number) else None


def _plain(value: float | None) -> str:
    if value is None:
        return "any"
    return str(int(value)) if value == int(value) else str(value)


def scores(answers: dict[str, p.Answer | None]) -> dict[str, float]:
    """SUS scores when all ten items (1-5) are answered: odd items count (r - 1), even ones
    (5 - r); `sus_sum` is 0-40 (what the paper reports), `sus_score` that times 2.5."""
    items = [answers.get(item) for item in p.SUS_ITEMS]
    ratings = [item for item in items if isinstance(item, int) and 1 <= item <= 5]
    if len(ratings) != len(items):
        return {}
    total = sum((rating - 1) if number % 2 == 1 else (5 - rating)
                for number, rating in enumerate(ratings, start=1))
    return {"sus_sum": float(total), "sus_score": total * 2.5}


# --- the practice gate ----------------------------------------------------------------------


def passes(settings: p.PracticeSettings, progress: float, average_speed: float) -> bool:
    return progress >= settings.pass_progress and average_speed >= settings.pass_speed


def practice_status(session: Session, participant_id: int,
                    settings: p.PracticeSettings) -> p.PracticeStatus:
    attempts = list(session.scalars(select(PracticeAttemptRow)
                                    .where(PracticeAttemptRow.participant_id == participant_id)
                                    .order_by(PracticeAttemptRow.id)))
    in_row = 0
    for attempt in reversed(attempts):
        if not attempt.passed:
            break
        in_row += 1
    done = in_row >= settings.passes_in_row or len(attempts) >= settings.max_attempts
    last = p.PracticeAttempt.model_validate(attempts[-1]) if attempts else None
    return p.PracticeStatus(required=settings.required, attempts=len(attempts),
                            passes_in_row=in_row, passes_needed=settings.passes_in_row,
                            max_attempts=settings.max_attempts,
                            pass_progress=settings.pass_progress,
                            pass_speed=settings.pass_speed, done=done, last=last)
