"""The study protocol's routes: consent, the two surveys, practice attempts, the debrief,
withdrawal, the event log and the submission's evaluation (its bonus).

Each route checks the participant's stage and moves it on in the same transaction as the answer
it stores, so a participant is never between two stages and an answer is never stored twice.
Study-wide listings (events, surveys, practice attempts, submissions) feed the exports.
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, status
from sqlalchemy import select
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from interpretrt.store import protocol as rules
from interpretrt.store.deps import DbDep, IdPath, get_or_404
from interpretrt.store.models import (
    EventRow,
    HistoryRow,
    JobRow,
    ParticipantRow,
    PracticeAttemptRow,
    StudyRow,
    SubmissionRow,
    SurveyResponseRow,
    utcnow,
)
from interpretrt.store.views import tested_count
from interpretrt.store_api import protocol_schemas as p
from interpretrt.store_api.errors import Conflict, InvalidInput, NotFound

router = APIRouter()


def _participant_and_protocol(session: Session, participant_id: int) -> tuple[
        ParticipantRow, p.ProtocolSettings | None]:
    participant = get_or_404(session, ParticipantRow, participant_id, "participant")
    return participant, rules.study_protocol(session.get(StudyRow, participant.study_id))


def _needs_protocol(participant: ParticipantRow,
                    protocol: p.ProtocolSettings | None) -> p.ProtocolSettings:
    if protocol is None:
        raise Conflict(f"participant {participant.id}'s study runs without a protocol (teaching "
                       "only): it has no consent, surveys, practice or debrief",
                       code="no_protocol")
    return protocol


def submission_view(session: Session, row: SubmissionRow | None) -> p.SubmissionView | None:
    if row is None:
        return None
    history = session.get(HistoryRow, row.history_entry_id) if row.history_entry_id else None
    participant = session.get(ParticipantRow, row.participant_id)
    protocol = rules.study_protocol(session.get(StudyRow, participant.study_id)) \
        if participant else None
    return p.SubmissionView(
        participant_id=row.participant_id, policy_id=row.policy_id,
        history_entry_id=row.history_entry_id, trial=row.trial,
        nominal_eas=history.nominal_eas if history else None, submitted_at=row.submitted_at,
        evaluation_job_id=row.evaluation_job_id, bonus_eas=row.bonus_eas, bonus=row.bonus,
        base_payment=protocol.bonus.base if protocol else None, evaluated_at=row.evaluated_at)


def _submission(session: Session, participant_id: int) -> SubmissionRow | None:
    return session.scalar(select(SubmissionRow)
                          .where(SubmissionRow.participant_id == participant_id))


def _required_submission(session: Session, participant_id: int) -> SubmissionRow:
    row = _submission(session, participant_id)
    if row is None:
        raise NotFound(f"participant {participant_id} has not submitted an agent",
                       code="submission_not_found")
    return row


def protocol_status(session: Session, participant: ParticipantRow) -> p.ProtocolStatus:
    study = session.get(StudyRow, participant.study_id)
    protocol = rules.study_protocol(study)
    visits = [p.StageVisit(stage=event.detail["to"], entered_at=event.created_at)
              for event in session.scalars(
                  select(EventRow).where(EventRow.participant_id == participant.id,
                                         EventRow.kind == "stage").order_by(EventRow.id))]
    forms = list(session.scalars(select(SurveyResponseRow.form)
                                 .where(SurveyResponseRow.participant_id == participant.id)
                                 .order_by(SurveyResponseRow.id)))
    practice = (rules.practice_status(session, participant.id, protocol.practice)
                if protocol is not None else None)
    return p.ProtocolStatus(
        participant_id=participant.id, condition=participant.condition,
        has_protocol=protocol is not None, stage=participant.stage,
        stages=visits, withdrawn_at=participant.withdrawn_at, settings=protocol,
        practice=practice, surveys=forms,
        tested_count=tested_count(session, participant.id),
        min_tests=study.min_tests if study else 0,
        submission=submission_view(session, _submission(session, participant.id)))


@router.get("/participants/{participant_id}/protocol")
def get_protocol(participant_id: IdPath, db: DbDep) -> p.ProtocolStatus:
    with db.read() as session:
        participant = get_or_404(session, ParticipantRow, participant_id, "participant")
        return protocol_status(session, participant)


@router.post("/participants/{participant_id}/consent")
def consent(participant_id: IdPath, body: p.ConsentAnswer, db: DbDep) -> p.ProtocolStatus:
    with db.transaction() as session:
        participant, protocol = _participant_and_protocol(session, participant_id)
        protocol = _needs_protocol(participant, protocol)
        rules.require_stage(participant, ("consent",), "giving consent")
        rules.log_event(session, participant.id, "consent", agree=body.agree)
        if body.agree:
            rules.enter_stage(session, participant, "background" if protocol.background_questions
                              else rules.stage_after_background(protocol))
        else:
            _withdraw(session, participant, "declined the consent form")
        session.flush()
        return protocol_status(session, participant)


def _withdraw(session: Session, participant: ParticipantRow, reason: str) -> None:
    participant.withdrawn_at = utcnow()
    participant.withdrawal_reason = reason
    rules.enter_stage(session, participant, "withdrawn", reason=reason)


@router.post("/participants/{participant_id}/withdraw")
def withdraw(participant_id: IdPath, body: p.Withdrawal, db: DbDep) -> p.ProtocolStatus:
    """Withdraw from the study: nothing is deleted, every row stays marked by `withdrawn_at`."""
    with db.transaction() as session:
        participant = get_or_404(session, ParticipantRow, participant_id, "participant")
        if participant.stage != "withdrawn":
            rules.require_stage(participant, [s for s in p.STAGES if s not in
                                              ("done", "withdrawn")], "withdrawing")
            _withdraw(session, participant, body.reason or "withdrew")
        session.flush()
        return protocol_status(session, participant)


#: The stage each survey is answered in.
SURVEY_STAGES: dict[str, p.Stage] = {"background": "background", "post_study": "questionnaire"}


@router.post("/participants/{participant_id}/surveys/{form}",
             status_code=status.HTTP_201_CREATED)
def answer_survey(participant_id: IdPath, form: p.SurveyForm, body: p.SurveyAnswers,
                  db: DbDep) -> p.SurveyResponse:
    try:
        return _answer_survey(participant_id, form, body, db)
    except IntegrityError:  # the same form sent twice at once: the first one won
        raise Conflict(f"participant {participant_id} already answered the {form} survey",
                       code="already_answered") from None


def _answer_survey(participant_id: int, form: p.SurveyForm, body: p.SurveyAnswers,
                   db: DbDep) -> p.SurveyResponse:
    with db.transaction() as session:
        participant, protocol = _participant_and_protocol(session, participant_id)
        protocol = _needs_protocol(participant, protocol)
        if session.scalar(select(SurveyResponseRow.id).where(
                SurveyResponseRow.participant_id == participant_id,
                SurveyResponseRow.form == form)) is not None:
            raise Conflict(f"participant {participant_id} already answered the {form} survey",
                           code="already_answered")
        rules.require_stage(participant, (SURVEY_STAGES[form],), f"answering the {form} survey")
        questions = (protocol.background_questions if form == "background"
                     else protocol.post_study_questions)
        answers = rules.check_answers(questions, body.answers)
        row = SurveyResponseRow(participant_id=participant_id, form=form, answers=answers,
                                scores=rules.scores(answers), created_at=utcnow())
        session.add(row)
        rules.log_event(session, participant_id, "survey", form=form)
        rules.enter_stage(session, participant, rules.stage_after_background(protocol)
                          if form == "background" else "debrief")
        session.flush()
        return p.SurveyResponse.model_validate(row)


@router.get("/participants/{participant_id}/surveys")
def list_surveys(participant_id: IdPath, db: DbDep) -> list[p.SurveyResponse]:
    with db.read() as session:
        get_or_404(session, ParticipantRow, participant_id, "participant")
        rows = session.scalars(select(SurveyResponseRow)
                               .where(SurveyResponseRow.participant_id == participant_id)
                               .order_by(SurveyResponseRow.id))
        return [p.SurveyResponse.model_validate(row) for row in rows]


@router.post("/participants/{participant_id}/practice-attempts",
             status_code=status.HTTP_201_CREATED)
def add_practice_attempt(participant_id: IdPath, body: p.PracticeAttemptCreate,
                         db: DbDep) -> p.PracticeStatus:
    """Record one practice lap (the gateway measures it from the drive); the gate is checked
    here and, once met, the participant moves on to teaching."""
    with db.transaction() as session:
        participant, protocol = _participant_and_protocol(session, participant_id)
        protocol = _needs_protocol(participant, protocol)
        rules.require_stage(participant, ("practice",), "a practice attempt")
        passed = rules.passes(protocol.practice, body.progress, body.average_speed)
        session.add(PracticeAttemptRow(participant_id=participant_id, track_seed=body.track_seed,
                                       progress=body.progress,
                                       average_speed=body.average_speed, steps=body.steps,
                                       passed=passed, created_at=utcnow()))
        rules.log_event(session, participant_id, "practice_attempt", passed=passed,
                        progress=round(body.progress, 4),
                        average_speed=round(body.average_speed, 2))
        session.flush()
        gate = rules.practice_status(session, participant_id, protocol.practice)
        if gate.done:
            rules.enter_stage(session, participant, "teaching",
                              reason="passed" if gate.passes_in_row >= gate.passes_needed
                              else "attempts used up")
        return gate


@router.post("/participants/{participant_id}/finish")
def finish(participant_id: IdPath, db: DbDep) -> p.ProtocolStatus:
    """The participant read the debrief: the study is over for them."""
    with db.transaction() as session:
        participant, protocol = _participant_and_protocol(session, participant_id)
        _needs_protocol(participant, protocol)
        if participant.stage != "done":
            rules.require_stage(participant, ("debrief",), "finishing")
            rules.enter_stage(session, participant, "done")
        session.flush()
        return protocol_status(session, participant)


# --- the event log --------------------------------------------------------------------------


def _event(row: EventRow) -> p.Event:
    return p.Event.model_validate(row)


@router.post("/participants/{participant_id}/events", status_code=status.HTTP_201_CREATED)
def add_event(participant_id: IdPath, body: p.EventCreate, db: DbDep) -> p.Event:
    with db.transaction() as session:
        get_or_404(session, ParticipantRow, participant_id, "participant")
        row = rules.log_event(session, participant_id, body.kind, **body.detail)
        session.flush()
        return _event(row)


@router.get("/participants/{participant_id}/events")
def list_events(participant_id: IdPath, db: DbDep) -> list[p.Event]:
    with db.read() as session:
        get_or_404(session, ParticipantRow, participant_id, "participant")
        rows = session.scalars(select(EventRow).where(EventRow.participant_id == participant_id)
                               .order_by(EventRow.id))
        return [_event(row) for row in rows]


# --- the submission's evaluation ------------------------------------------------------------


@router.get("/participants/{participant_id}/submission")
def get_submission(participant_id: IdPath, db: DbDep) -> p.SubmissionView:
    with db.read() as session:
        get_or_404(session, ParticipantRow, participant_id, "participant")
        view = submission_view(session, _submission(session, participant_id))
    if view is None:
        raise NotFound(f"participant {participant_id} has not submitted an agent",
                       code="submission_not_found")
    return view


@router.put("/participants/{participant_id}/submission/evaluation")
def set_submission_evaluation(participant_id: IdPath, body: p.SubmissionEvaluation,
                              db: DbDep) -> p.SubmissionView:
    """Record the bonus evaluation: the average speed from rest at unseen positions, and the
    bonus it earns under the study's rule (the store computes it, not the worker)."""
    with db.transaction() as session:
        participant, protocol = _participant_and_protocol(session, participant_id)
        row = _required_submission(session, participant_id)
        _known_job(session, body.job_id)
        if row.evaluated_at is None:
            row.evaluation_job_id = body.job_id or row.evaluation_job_id
            row.bonus_eas = body.bonus_eas
            row.bonus = protocol.bonus.amount(body.bonus_eas) if protocol else None
            row.evaluated_at = utcnow()
            rules.log_event(session, participant_id, "evaluated", bonus_eas=body.bonus_eas,
                            bonus=row.bonus)
        session.flush()
        view = submission_view(session, row)
        assert view is not None
        return view


@router.put("/participants/{participant_id}/submission/evaluation-job")
def set_submission_evaluation_job(participant_id: IdPath, body: p.SubmissionEvaluationJob,
                                  db: DbDep) -> p.SubmissionView:
    with db.transaction() as session:
        get_or_404(session, ParticipantRow, participant_id, "participant")
        row = _required_submission(session, participant_id)
        _known_job(session, body.job_id)
        row.evaluation_job_id = body.job_id
        session.flush()
        view = submission_view(session, row)
        assert view is not None
        return view


def _known_job(session: Session, job_id: str | None) -> None:
    if job_id is not None and session.get(JobRow, job_id) is None:
        raise InvalidInput(f"no job with id {job_id!r}; send the evaluation job's id",
                           code="unknown_job")


# --- study-wide listings (exports) ----------------------------------------------------------


def _of_study(session: Session, model: Any, study_id: int) -> list[Any]:
    get_or_404(session, StudyRow, study_id, "study")
    return list(session.scalars(
        select(model).join(ParticipantRow, ParticipantRow.id == model.participant_id)
        .where(ParticipantRow.study_id == study_id).order_by(model.id)))


@router.get("/studies/{study_id}/events")
def study_events(study_id: IdPath, db: DbDep) -> list[p.Event]:
    with db.read() as session:
        return [_event(row) for row in _of_study(session, EventRow, study_id)]


@router.get("/studies/{study_id}/surveys")
def study_surveys(study_id: IdPath, db: DbDep) -> list[p.SurveyResponse]:
    with db.read() as session:
        return [p.SurveyResponse.model_validate(row)
                for row in _of_study(session, SurveyResponseRow, study_id)]


@router.get("/studies/{study_id}/practice-attempts")
def study_practice(study_id: IdPath, db: DbDep) -> list[p.PracticeAttempt]:
    with db.read() as session:
        return [p.PracticeAttempt.model_validate(row)
                for row in _of_study(session, PracticeAttemptRow, study_id)]


@router.get("/studies/{study_id}/submissions")
def study_submissions(study_id: IdPath, db: DbDep) -> list[p.SubmissionView]:
    with db.read() as session:
        views = [submission_view(session, row)
                 for row in _of_study(session, SubmissionRow, study_id)]
        return [view for view in views if view is not None]
