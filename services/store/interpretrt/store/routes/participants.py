"""Studies, participants and their agents: creation with balanced assignment, join codes and
tokens, the agent's current structure, the performance history and the final submission."""

from __future__ import annotations

import secrets

from fastapi import APIRouter, Response, status
from sqlalchemy import select, update
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from interpretrt.store import protocol as rules
from interpretrt.store.assignment import condition_for
from interpretrt.store.deps import DbDep, IdPath, PageDep, get_or_404, rows_of_participant
from interpretrt.store.join_codes import hash_token, new_join_code, new_token, normalise_join_code
from interpretrt.store.models import (
    AgentRow,
    HistoryRow,
    JobRow,
    ParticipantRow,
    PolicyRow,
    RolloutRow,
    StudyRow,
    SubmissionRow,
    utcnow,
)
from interpretrt.store.result_keys import check_claim, insert_once
from interpretrt.store.views import (
    agent_view,
    history_view,
    participant_status_view,
    participant_view,
    participant_views,
    study_view,
    tested_count,
)
from interpretrt.store_api import protocol_schemas as p
from interpretrt.store_api import schemas as s
from interpretrt.store_api.errors import Conflict, InvalidInput, NotFound, Unauthorized

router = APIRouter()


# --- studies --------------------------------------------------------------------------------


@router.post("/studies", status_code=status.HTTP_201_CREATED)
def create_study(body: s.StudyCreate, db: DbDep) -> s.Study:
    seed = body.seed if body.seed is not None else secrets.randbelow(2**31)
    try:
        with db.transaction() as session:
            if session.scalar(select(StudyRow.id).where(StudyRow.name == body.name)):
                raise Conflict(f"a study named {body.name!r} exists; choose another name",
                               code="study_exists")
            row = StudyRow(name=body.name, description=body.description,
                           assignment=body.assignment, block_size=body.block_size,
                           min_tests=body.min_tests, seed=seed, enrolled=0,
                           protocol=(body.protocol.model_dump(mode="json")
                                     if body.protocol is not None else None))
            session.add(row)
            session.flush()
            return study_view(session, row)
    except IntegrityError as exc:  # a concurrent create with the same name won the race
        raise Conflict(f"a study named {body.name!r} exists; choose another name",
                       code="study_exists") from exc


@router.get("/studies")
def list_studies(db: DbDep, page: PageDep) -> list[s.Study]:
    with db.read() as session:
        rows = session.scalars(select(StudyRow).where(*page.where(StudyRow.id))
                               .order_by(StudyRow.id).limit(page.limit)).all()
        return [study_view(session, row) for row in rows]


@router.get("/studies/{study_id}")
def get_study(study_id: IdPath, db: DbDep) -> s.Study:
    with db.read() as session:
        return study_view(session, get_or_404(session, StudyRow, study_id, "study"))


# --- participants ---------------------------------------------------------------------------


def _no_participant(participant_id: int) -> NotFound:
    # The same error `get_or_404` raises, for routes that look the row up in a larger query.
    return NotFound(f"no participant with id {participant_id}", code="participant_not_found")


def _next_condition(session: Session, study: StudyRow) -> tuple[s.Condition, int]:
    # One atomic increment hands out the slot: concurrent joins never share an index.
    enrolled = session.execute(
        update(StudyRow).where(StudyRow.id == study.id)
        .values(enrolled=StudyRow.enrolled + 1).returning(StudyRow.enrolled)
    ).scalar_one()
    index = int(enrolled) - 1
    return condition_for(index, study.assignment, study.block_size, study.seed), index


def _unused_join_code(session: Session) -> str:
    for _ in range(20):
        code = new_join_code()
        taken = session.scalar(select(ParticipantRow.id).where(ParticipantRow.join_code == code))
        if taken is None:
            return code
    raise Conflict("could not draw an unused join code; try again", code="join_code_exhausted")


@router.post("/studies/{study_id}/participants", status_code=status.HTTP_201_CREATED)
def create_participant(study_id: IdPath, body: s.ParticipantCreate, db: DbDep) -> s.Participant:
    with db.transaction() as session:
        study = get_or_404(session, StudyRow, study_id, "study")
        index: int | None = None
        condition = body.condition
        if condition is None:
            condition, index = _next_condition(session, study)
        stage = rules.first_stage(rules.study_protocol(study))
        row = ParticipantRow(study_id=study.id, label=body.label,
                             join_code=_unused_join_code(session), condition=condition,
                             enrolment_index=index, stage=stage, stage_entered_at=utcnow())
        session.add(row)
        session.flush()
        rules.log_event(session, row.id, "stage", **{"from": None, "to": stage})
        kind = "structured" if condition == "interpret" else "mlp"
        session.add(AgentRow(participant_id=row.id, kind=kind, structure_version=0))
        session.flush()
        return participant_view(session, row)


@router.get("/studies/{study_id}/participants")
def list_participants(study_id: IdPath, db: DbDep, page: PageDep) -> list[s.Participant]:
    with db.read() as session:
        get_or_404(session, StudyRow, study_id, "study")
        return participant_views(session, ParticipantRow.study_id == study_id,
                                 *page.where(ParticipantRow.id), limit=page.limit)


@router.get("/participants/{participant_id}")
def get_participant(participant_id: IdPath, db: DbDep) -> s.Participant:
    with db.read() as session:
        found = participant_views(session, ParticipantRow.id == participant_id)
    if not found:
        raise _no_participant(participant_id)
    return found[0]


@router.get("/participants/{participant_id}/status")
def get_participant_status(participant_id: IdPath, db: DbDep) -> s.ParticipantStatus:
    """The participant with its agent's current policy and its study's minimum of tests."""
    with db.read() as session:
        status = participant_status_view(session, participant_id)
    if status is None:
        raise _no_participant(participant_id)
    return status


@router.post("/participants/join")
def join(body: s.JoinRequest, db: DbDep) -> s.ParticipantCredentials:
    code = normalise_join_code(body.join_code)
    if code is None:
        raise InvalidInput("a join code is 8 letters and digits such as ABCD-EFGH; check what "
                           "you typed", code="invalid_join_code")
    with db.transaction() as session:
        row = session.scalar(select(ParticipantRow).where(ParticipantRow.join_code == code))
        if row is None:
            raise NotFound(f"no participant has the join code {code}", code="unknown_join_code")
        token = new_token()
        # A fresh token replaces the previous one, whose hash no longer matches anything.
        row.token_hash = hash_token(token)
        rules.log_event(session, row.id, "joined", again=row.joined_at is not None)
        row.joined_at = row.joined_at or utcnow()
        session.flush()
        return s.ParticipantCredentials(participant=participant_view(session, row), token=token)


@router.post("/participants/authenticate")
def authenticate(body: s.TokenCheck, db: DbDep) -> s.Participant:
    with db.read() as session:
        found = participant_views(session, ParticipantRow.token_hash == hash_token(body.token))
    if not found:
        raise Unauthorized("this participant token is not valid (join again for a new one)",
                           code="invalid_participant_token")
    return found[0]


# --- the agent ------------------------------------------------------------------------------


def _agent(session: Session, participant_id: int) -> AgentRow:
    get_or_404(session, ParticipantRow, participant_id, "participant")
    return session.scalars(select(AgentRow)
                           .where(AgentRow.participant_id == participant_id)).one()


@router.get("/participants/{participant_id}/agent")
def get_agent(participant_id: IdPath, db: DbDep) -> s.Agent:
    with db.read() as session:
        return agent_view(session, _agent(session, participant_id))


@router.put("/participants/{participant_id}/agent/structure")
def set_structure(participant_id: IdPath, body: s.AgentStructureSet, db: DbDep) -> s.Agent:
    with db.transaction() as session:
        agent = _agent(session, participant_id)
        if agent.kind != "structured":
            raise Conflict(f"participant {participant_id} is in the baseline condition; its MLP "
                           "agent has no structure", code="baseline_has_no_structure")
        agent.structure = body.structure.model_dump(mode="json")
        agent.structure_version += 1
        agent.structure_job_id = body.job_id
        agent.updated_at = utcnow()
        session.flush()
        return agent_view(session, agent)


# --- history and submission -----------------------------------------------------------------


def _own_policy(session: Session, participant_id: int, policy_id: int) -> PolicyRow:
    policy = session.get(PolicyRow, policy_id)
    if policy is None or policy.participant_id != participant_id:
        raise NotFound(f"participant {participant_id} has no policy {policy_id}",
                       code="policy_not_found")
    return policy


@router.post("/participants/{participant_id}/history", status_code=status.HTTP_201_CREATED)
def add_history(participant_id: IdPath, body: s.HistoryCreate, db: DbDep,
                response: Response) -> s.HistoryEntry:
    """Add the policy's history entry; its existing entry again (200) if it has one."""
    with db.transaction() as session:
        get_or_404(session, ParticipantRow, participant_id, "participant")
        _own_policy(session, participant_id, body.policy_id)
        if body.job_id is not None and session.get(JobRow, body.job_id) is None:
            raise InvalidInput(f"no job with id {body.job_id!r}; send the id of the test job, "
                               "or leave job_id out", code="unknown_job")
        check_claim(session, body.job_id, body.attempt)
        if body.rollout_id is not None:
            rollout = session.get(RolloutRow, body.rollout_id)
            if rollout is None or rollout.policy_id != body.policy_id:
                raise InvalidInput(f"rollout {body.rollout_id} is not a rollout of policy "
                                   f"{body.policy_id}", code="rollout_mismatch")
        row = HistoryRow(participant_id=participant_id, policy_id=body.policy_id,
                         nominal_eas=body.nominal_eas, rollout_id=body.rollout_id,
                         job_id=body.job_id)
        row, created = insert_once(session, row, lambda: session.scalars(
            select(HistoryRow).where(HistoryRow.policy_id == body.policy_id)).first())
        if not created:
            response.status_code = status.HTTP_200_OK
        session.flush()
        return history_view(row)


@router.get("/participants/{participant_id}/history")
def list_history(participant_id: IdPath, db: DbDep) -> list[s.HistoryEntry]:
    with db.read() as session:
        rows = rows_of_participant(session, participant_id, HistoryRow,
                                   order_by=(HistoryRow.id,))
        return [history_view(row) for row in rows]


@router.post("/participants/{participant_id}/submission")
def submit(participant_id: IdPath, body: p.SubmissionCreate, db: DbDep) -> s.Participant:
    """Submit a trial (a history entry) as the final agent: teaching ends here."""
    try:
        return _submit(participant_id, body, db)
    except IntegrityError:
        # A concurrent submission committed first; answering again sees it (no-op or 409).
        return _submit(participant_id, body, db)


def _chosen_trial(session: Session, participant_id: int,
                  body: p.SubmissionCreate) -> tuple[int, HistoryRow | None, int | None]:
    """(policy id, its history entry, the entry's 1-based trial number) for the submission."""
    history = list(session.scalars(select(HistoryRow)
                                   .where(HistoryRow.participant_id == participant_id)
                                   .order_by(HistoryRow.id)))
    trial_of = {entry.id: number for number, entry in enumerate(history, start=1)}
    if body.history_entry_id is not None:
        entry = next((e for e in history if e.id == body.history_entry_id), None)
        if entry is None:
            raise NotFound(f"participant {participant_id} has no history entry "
                           f"{body.history_entry_id}", code="history_entry_not_found")
        if body.policy_id is not None and body.policy_id != entry.policy_id:
            raise InvalidInput(f"history entry {entry.id} is policy {entry.policy_id}, not "
                               f"{body.policy_id}: send one of the two", code="trial_mismatch")
        return entry.policy_id, entry, trial_of[entry.id]
    if body.policy_id is not None:
        _own_policy(session, participant_id, body.policy_id)
        entry = next((e for e in history if e.policy_id == body.policy_id), None)
        return body.policy_id, entry, trial_of[entry.id] if entry else None
    if not history:
        raise Conflict(f"participant {participant_id} has no trained agent to submit yet: "
                       "train and test one first", code="nothing_to_submit")
    return history[-1].policy_id, history[-1], len(history)


def _submit(participant_id: int, body: p.SubmissionCreate, db: DbDep) -> s.Participant:
    with db.transaction() as session:
        participant = get_or_404(session, ParticipantRow, participant_id, "participant")
        policy_id, entry, trial = _chosen_trial(session, participant_id, body)
        existing = session.scalar(select(SubmissionRow)
                                  .where(SubmissionRow.participant_id == participant_id))
        if existing is not None:
            if existing.policy_id == policy_id:
                return participant_view(session, participant)  # the same submission again
            raise Conflict(f"participant {participant_id} already submitted trial "
                           f"{existing.trial or '?'} (policy {existing.policy_id}); a "
                           "submission is final", code="already_submitted")
        rules.require_teaching(participant, "submitting")
        study = session.get(StudyRow, participant.study_id)
        needed = study.min_tests if study else 0
        tested = tested_count(session, participant_id)
        if tested < needed:
            raise Conflict(f"the agent was tested {tested} time(s); test it at least {needed} "
                           "times before submitting", code="not_tested_enough",
                           details={"tested": tested, "required": needed})
        session.add(SubmissionRow(participant_id=participant_id, policy_id=policy_id,
                                  history_entry_id=entry.id if entry else None, trial=trial))
        rules.log_event(session, participant_id, "submit", policy_id=policy_id, trial=trial)
        protocol = rules.study_protocol(study)
        rules.enter_stage(session, participant,
                          "questionnaire" if protocol is not None else "done")
        session.flush()
        return participant_view(session, participant)
