"""Rows to response models: what the API shows of each table.

Some views need a second look at the database (a participant's tested count, a study's group
sizes), so every function takes the open session. None of them loads a deferred blob.
"""

from __future__ import annotations

from typing import Any

from sqlalchemy import func, select
from sqlalchemy.orm import Session

from interpretrt.store.models import (
    AgentRow,
    AuditRow,
    DemonstrationRow,
    EvaluationRow,
    HistoryRow,
    InstructionRow,
    JobRow,
    ParticipantRow,
    PolicyRow,
    RolloutRow,
    StudyRow,
    SubmissionRow,
)
from interpretrt.store_api import schemas as s


def study_view(session: Session, row: StudyRow) -> s.Study:
    counts = dict(session.execute(
        select(ParticipantRow.condition, func.count())
        .where(ParticipantRow.study_id == row.id).group_by(ParticipantRow.condition)
    ).tuples().all())
    per_condition = {condition: int(counts.get(condition, 0)) for condition in s.CONDITIONS}
    return s.Study(id=row.id, name=row.name, description=row.description,
                   assignment=row.assignment, block_size=row.block_size,
                   min_tests=row.min_tests, seed=row.seed, enrolled=row.enrolled,
                   participants_per_condition=per_condition, protocol=row.protocol,
                   created_at=row.created_at)


def tested_count(session: Session, participant_id: int) -> int:
    return int(session.scalar(
        select(func.count()).select_from(RolloutRow).where(
            RolloutRow.participant_id == participant_id,
            RolloutRow.purpose.in_(s.TESTED_PURPOSES))
    ) or 0)


def _figures() -> tuple[Any, ...]:
    """What a participant's row does not hold, as subqueries correlated with `participants`,
    so one statement reads a participant (or a whole study's) with its figures."""
    def of(column: Any, table: Any, *where: Any) -> Any:
        key = table.participant_id == ParticipantRow.id
        return select(column).where(key, *where).scalar_subquery()

    return (
        of(AgentRow.id, AgentRow).label("agent_id"),
        of(func.count(RolloutRow.id), RolloutRow,
           RolloutRow.purpose.in_(s.TESTED_PURPOSES)).label("tested_count"),
        of(SubmissionRow.policy_id, SubmissionRow).label("submitted_policy_id"),
        of(SubmissionRow.submitted_at, SubmissionRow).label("submitted_at"),
    )


PARTICIPANT_FIGURES = _figures()
#: The newest policy of the participant: the agent's current policy.
CURRENT_POLICY_ID = (select(func.max(PolicyRow.id))
                     .where(PolicyRow.participant_id == ParticipantRow.id)
                     .scalar_subquery().label("current_policy_id"))


def _participant_fields(row: ParticipantRow, figures: Any) -> dict[str, Any]:
    return {"id": row.id, "study_id": row.study_id, "label": row.label,
            "join_code": row.join_code, "condition": row.condition,
            "enrolment_index": row.enrolment_index, "agent_id": int(figures.agent_id or 0),
            "tested_count": int(figures.tested_count or 0),
            "submitted_policy_id": figures.submitted_policy_id,
            "submitted_at": figures.submitted_at, "joined_at": row.joined_at,
            "stage": row.stage, "withdrawn_at": row.withdrawn_at,
            "created_at": row.created_at}


def _participant(row: ParticipantRow, figures: Any) -> s.Participant:
    return s.Participant(**_participant_fields(row, figures))


def participant_view(session: Session, row: ParticipantRow) -> s.Participant:
    figures = session.execute(select(*PARTICIPANT_FIGURES)
                              .where(ParticipantRow.id == row.id)).one()
    return _participant(row, figures)


def participant_views(session: Session, *where: Any,
                      limit: int | None = None) -> list[s.Participant]:
    """Every participant matching `where` (the first `limit`), by id, with their figures: one
    statement."""
    rows = session.execute(select(ParticipantRow, *PARTICIPANT_FIGURES).where(*where)
                           .order_by(ParticipantRow.id).limit(limit)).all()
    return [_participant(row[0], row) for row in rows]


def participant_status_view(session: Session, participant_id: int) -> s.ParticipantStatus | None:
    """The participant, its agent's current policy and its study's minimum: one statement."""
    row = session.execute(
        select(ParticipantRow, *PARTICIPANT_FIGURES, CURRENT_POLICY_ID, StudyRow.min_tests)
        .join(StudyRow, StudyRow.id == ParticipantRow.study_id)
        .where(ParticipantRow.id == participant_id)).one_or_none()
    if row is None:
        return None
    return s.ParticipantStatus(**_participant_fields(row[0], row),
                               current_policy_id=row.current_policy_id, min_tests=row.min_tests)


def agent_view(session: Session, row: AgentRow) -> s.Agent:
    current = session.scalar(select(func.max(PolicyRow.id))
                             .where(PolicyRow.participant_id == row.participant_id))
    return s.Agent(id=row.id, participant_id=row.participant_id,
                   kind=row.kind,
                   structure=row.structure, structure_version=row.structure_version,
                   structure_job_id=row.structure_job_id, current_policy_id=current,
                   updated_at=row.updated_at)


def instruction_view(row: InstructionRow) -> s.Instruction:
    return s.Instruction.model_validate(row)


def demonstration_view(row: DemonstrationRow) -> s.Demonstration:
    return s.Demonstration(id=row.id, participant_id=row.participant_id,
                           track_seed=row.track_seed, start=row.start, length=row.length,
                           source=row.source, metrics=row.metrics, used=row.used,
                           discarded=row.discarded, interrupted=row.interrupted, note=row.note,
                           has_thumbnail=row.has_thumbnail, npz_bytes=row.npz_bytes,
                           sha256=row.sha256, created_at=row.created_at,
                           updated_at=row.updated_at)


def policy_view(row: PolicyRow) -> s.Policy:
    return s.Policy(id=row.id, participant_id=row.participant_id, job_id=row.job_id,
                    kind=row.kind,
                    instructions=row.instructions, demonstration_ids=row.demonstration_ids,
                    variables=row.variables, description=row.description,
                    connections=row.connections, code=row.code, summary=row.summary,
                    loss_curve=row.loss_curve, nominal_eas=row.nominal_eas,
                    weights_bytes=row.weights_bytes, created_at=row.created_at)


def rollout_view(row: RolloutRow) -> s.Rollout:
    return s.Rollout(id=row.id, policy_id=row.policy_id, participant_id=row.participant_id,
                     job_id=row.job_id, purpose=row.purpose,
                     track_seed=row.track_seed, start=row.start, metrics=row.metrics,
                     eas=row.eas, has_trajectory=row.has_trajectory,
                     has_thumbnail=row.has_thumbnail, created_at=row.created_at)


def evaluation_view(row: EvaluationRow) -> s.Evaluation:
    return s.Evaluation.model_validate(row)


def history_view(row: HistoryRow) -> s.HistoryEntry:
    return s.HistoryEntry.model_validate(row)


def job_view(row: JobRow) -> s.Job:
    return s.Job.model_validate(row)


def audit_view(row: AuditRow) -> s.AuditEntry:
    return s.AuditEntry.model_validate(row)
