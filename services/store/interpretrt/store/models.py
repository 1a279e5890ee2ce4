"""The store's tables as SQLAlchemy 2 models (typed `Mapped[...]`).

A participant's agent is its `agents` row (the current structure) plus everything keyed by the
participant: instructions, demonstrations, policies, rollouts and the performance history. Large
payloads (npz, safetensors, PNG) are `deferred` columns, so listings never load them. Times are
stored as naive UTC and read back as aware UTC (`UtcDateTime`), the same on SQLite and PostgreSQL.

The schema is created by the Alembic migrations in `migrations/`, never by `create_all` in
production code; a test checks the two agree.
"""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

from sqlalchemy import (
    JSON,
    BigInteger,
    Boolean,
    DateTime,
    Float,
    ForeignKey,
    Index,
    Integer,
    LargeBinary,
    MetaData,
    String,
    Text,
    TypeDecorator,
    text,
)
from sqlalchemy.orm import DeclarativeBase, Mapped, deferred, mapped_column


def utcnow() -> datetime:
    return datetime.now(UTC)


class UtcDateTime(TypeDecorator[datetime]):
    """A timestamp kept as naive UTC in the database and handed out as aware UTC."""

    impl = DateTime
    cache_ok = True

    def process_bind_param(self, value: datetime | None, dialect: Any) -> datetime | None:
        if value is None:
            return None
        if value.tzinfo is None:
            raise ValueError("UtcDateTime needs an aware datetime")
        return value.astimezone(UTC).replace(tzinfo=None)

    def process_result_value(self, value: datetime | None, dialect: Any) -> datetime | None:
        return None if value is None else value.replace(tzinfo=UTC)


# Constraint names are fixed so migrations on both backends name them the same way.
NAMING = {
    "ix": "ix_%(column_0_label)s",
    "uq": "uq_%(table_name)s_%(column_0_name)s",
    "ck": "ck_%(table_name)s_%(constraint_name)s",
    "fk": "fk_%(table_name)s_%(column_0_name)s_%(referred_table_name)s",
    "pk": "pk_%(table_name)s",
}


class Base(DeclarativeBase):
    metadata = MetaData(naming_convention=NAMING)


class StudyRow(Base):
    __tablename__ = "studies"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200), unique=True)
    description: Mapped[str] = mapped_column(Text, default="")
    assignment: Mapped[str] = mapped_column(String(20))
    block_size: Mapped[int] = mapped_column(Integer)
    min_tests: Mapped[int] = mapped_column(Integer)
    seed: Mapped[int] = mapped_column(BigInteger)
    #: The study protocol (`ProtocolSettings` as JSON); None: teaching only, no stages before it.
    protocol: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    #: Participants assigned so far; incremented atomically to hand out assignment slots.
    enrolled: Mapped[int] = mapped_column(Integer, default=0)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)


class ParticipantRow(Base):
    __tablename__ = "participants"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    study_id: Mapped[int] = mapped_column(ForeignKey("studies.id"), index=True)
    label: Mapped[str | None] = mapped_column(String(100))
    join_code: Mapped[str] = mapped_column(String(16), unique=True)
    #: SHA-256 of the participant's token; the token itself is never stored.
    token_hash: Mapped[str | None] = mapped_column(String(64), unique=True)
    condition: Mapped[str] = mapped_column(String(20))
    #: Position in the study's balanced assignment; None when the experimenter chose the condition.
    enrolment_index: Mapped[int | None] = mapped_column(Integer)
    joined_at: Mapped[datetime | None] = mapped_column(UtcDateTime)
    #: Where the participant stands in the protocol (`protocol_schemas.STAGES`); every change is
    #: also an event of kind `stage` with its time.
    stage: Mapped[str] = mapped_column(String(20), default="teaching",
                                       server_default="teaching")
    stage_entered_at: Mapped[datetime | None] = mapped_column(UtcDateTime)
    #: Set when the participant withdrew: their data stays, marked.
    withdrawn_at: Mapped[datetime | None] = mapped_column(UtcDateTime)
    withdrawal_reason: Mapped[str] = mapped_column(Text, default="", server_default="")
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)


class AgentRow(Base):
    __tablename__ = "agents"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(ForeignKey("participants.id"), unique=True)
    kind: Mapped[str] = mapped_column(String(20))
    structure: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    structure_version: Mapped[int] = mapped_column(Integer, default=0)
    structure_job_id: Mapped[str | None] = mapped_column(String(64))
    updated_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)


class InstructionRow(Base):
    __tablename__ = "instructions"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(ForeignKey("participants.id"), index=True)
    text: Mapped[str] = mapped_column(Text)
    position: Mapped[int] = mapped_column(Integer)
    used: Mapped[bool] = mapped_column(Boolean, default=True)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)


class DemonstrationRow(Base):
    __tablename__ = "demonstrations"
    __table_args__ = (Index("uq_demonstrations_drive_key", "drive_key", unique=True),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(ForeignKey("participants.id"), index=True)
    track_seed: Mapped[int] = mapped_column(BigInteger)
    start: Mapped[dict[str, Any]] = mapped_column(JSON)
    length: Mapped[int] = mapped_column(Integer)
    source: Mapped[str] = mapped_column(String(100))
    metrics: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    #: The (observation, action) arrays as the npz of `Demonstration.to_npz()`.
    npz: Mapped[bytes] = deferred(mapped_column(LargeBinary))
    npz_bytes: Mapped[int] = mapped_column(Integer)
    sha256: Mapped[str] = mapped_column(String(64))
    thumbnail: Mapped[bytes | None] = deferred(mapped_column(LargeBinary))
    has_thumbnail: Mapped[bool] = mapped_column(Boolean, default=False)
    used: Mapped[bool] = mapped_column(Boolean, default=True)
    #: The participant discarded it (it stays, for the record, but is never listed to them).
    discarded: Mapped[bool] = mapped_column(Boolean, default=False, server_default=text("false"))
    #: The drive ended without the participant's stop (connection lost, server stopped).
    interrupted: Mapped[bool] = mapped_column(Boolean, default=False,
                                              server_default=text("false"))
    #: Why it was stored as it was, in words ("shorter than 50 steps: stored as not used").
    note: Mapped[str] = mapped_column(Text, default="", server_default="")
    #: The simulator's id of the live drive it was recorded in (None: an upload). The gateway
    #: and the simulator both store a drive under it; the second gets the first's row back.
    drive_key: Mapped[str | None] = mapped_column(String(64), nullable=True)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    updated_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)


#: The rows `uq_jobs_one_active_train_and_test` covers.
ACTIVE_TRAIN_AND_TEST = text("kind = 'train_and_test' AND state IN ('queued', 'running')")


class JobRow(Base):
    __tablename__ = "jobs"
    __table_args__ = (
        Index("ix_jobs_state_deadline", "state", "deadline"),
        Index("ix_jobs_state_queued_at", "state", "queued_at"),
        # One train-and-test in flight per participant, enforced by the database so that two
        # submits at the same instant cannot both get through.
        Index("uq_jobs_one_active_train_and_test", "participant_id", unique=True,
              sqlite_where=ACTIVE_TRAIN_AND_TEST, postgresql_where=ACTIVE_TRAIN_AND_TEST),
    )

    #: Also the Celery task id and the idempotency key of the create.
    id: Mapped[str] = mapped_column(String(64), primary_key=True)
    kind: Mapped[str] = mapped_column(String(20))
    state: Mapped[str] = mapped_column(String(20))
    participant_id: Mapped[int | None] = mapped_column(ForeignKey("participants.id"), index=True)
    parent_id: Mapped[str | None] = mapped_column(ForeignKey("jobs.id"), index=True)
    payload: Mapped[dict[str, Any]] = mapped_column(JSON)
    result: Mapped[dict[str, Any] | None] = mapped_column(JSON)
    error: Mapped[str | None] = mapped_column(Text)
    retryable: Mapped[bool] = mapped_column(Boolean, default=False)
    progress: Mapped[float] = mapped_column(Float, default=0.0)
    stage: Mapped[str | None] = mapped_column(String(100))
    stage_started_at: Mapped[datetime | None] = mapped_column(UtcDateTime)
    message: Mapped[str | None] = mapped_column(Text)
    #: Seconds spent per stage: {"train": 12.3, "test": 4.5}.
    stage_timings: Mapped[dict[str, float]] = mapped_column(JSON)
    attempts: Mapped[int] = mapped_column(Integer, default=0)
    max_attempts: Mapped[int] = mapped_column(Integer)
    lease_seconds: Mapped[float] = mapped_column(Float)
    worker: Mapped[str | None] = mapped_column(String(200))
    #: End of the current claim's lease; a `running` job past it may be claimed again.
    deadline: Mapped[datetime | None] = mapped_column(UtcDateTime)
    #: Seconds without a heartbeat after which the claim's worker is presumed dead, as the
    #: claiming worker asked (a few missed beats); None: the claim has only its lease.
    heartbeat_seconds: Mapped[float | None] = mapped_column(Float)
    #: End of the current heartbeat window; a `running` job past it may be claimed again even
    #: while its lease runs.
    heartbeat_deadline: Mapped[datetime | None] = mapped_column(UtcDateTime)
    #: How often the reconciler sent the job again.
    resends: Mapped[int] = mapped_column(Integer, default=0)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    #: When the job last entered `queued` (created, retried or re-sent).
    queued_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    started_at: Mapped[datetime | None] = mapped_column(UtcDateTime)
    finished_at: Mapped[datetime | None] = mapped_column(UtcDateTime)


class PolicyRow(Base):
    __tablename__ = "policies"
    #: One policy per train job: a retried stage gets the first one back, never a second.
    __table_args__ = (Index("uq_policies_job_id", "job_id", unique=True),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(ForeignKey("participants.id"), index=True)
    job_id: Mapped[str | None] = mapped_column(ForeignKey("jobs.id"))
    kind: Mapped[str] = mapped_column(String(20))
    #: Snapshot of the used instructions: [{"id": 3, "text": "slow down before turns"}].
    instructions: Mapped[list[dict[str, Any]]] = mapped_column(JSON)
    demonstration_ids: Mapped[list[int]] = mapped_column(JSON)
    variables: Mapped[str] = mapped_column(Text, default="")
    description: Mapped[str] = mapped_column(Text, default="")
    connections: Mapped[str] = mapped_column(Text, default="")
    code: Mapped[str] = mapped_column(Text, default="")
    summary: Mapped[str] = mapped_column(Text, default="")
    loss_curve: Mapped[list[float]] = mapped_column(JSON)
    nominal_eas: Mapped[float | None] = mapped_column(Float)
    #: The policy artefact (safetensors: weights plus string metadata).
    weights: Mapped[bytes] = deferred(mapped_column(LargeBinary))
    weights_bytes: Mapped[int] = mapped_column(Integer)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)


class RolloutRow(Base):
    __tablename__ = "rollouts"
    #: One rollout per (job, purpose): a stalled-and-resumed test stage cannot add a second
    #: tested drive. Rollouts without a job (NULL) are not keyed.
    __table_args__ = (Index("uq_rollouts_job_id_purpose", "job_id", "purpose", unique=True),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    policy_id: Mapped[int] = mapped_column(ForeignKey("policies.id"), index=True)
    participant_id: Mapped[int] = mapped_column(ForeignKey("participants.id"), index=True)
    job_id: Mapped[str | None] = mapped_column(ForeignKey("jobs.id"))
    purpose: Mapped[str] = mapped_column(String(20))
    track_seed: Mapped[int] = mapped_column(BigInteger)
    start: Mapped[dict[str, Any]] = mapped_column(JSON)
    metrics: Mapped[dict[str, Any]] = mapped_column(JSON)
    eas: Mapped[float | None] = mapped_column(Float)
    trajectory: Mapped[bytes | None] = deferred(mapped_column(LargeBinary))
    has_trajectory: Mapped[bool] = mapped_column(Boolean, default=False)
    thumbnail: Mapped[bytes | None] = deferred(mapped_column(LargeBinary))
    has_thumbnail: Mapped[bool] = mapped_column(Boolean, default=False)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)


class EvaluationRow(Base):
    __tablename__ = "evaluations"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    policy_id: Mapped[int] = mapped_column(ForeignKey("policies.id"), index=True)
    job_id: Mapped[str | None] = mapped_column(ForeignKey("jobs.id"))
    suite: Mapped[str] = mapped_column(String(200))
    summary: Mapped[dict[str, Any]] = mapped_column(JSON)
    results: Mapped[list[dict[str, Any]]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)


class HistoryRow(Base):
    __tablename__ = "history_entries"
    #: One entry per policy (one per train-and-test).
    __table_args__ = (Index("uq_history_entries_policy_id", "policy_id", unique=True),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(ForeignKey("participants.id"), index=True)
    policy_id: Mapped[int] = mapped_column(ForeignKey("policies.id"))
    #: The test job that added the entry, if a job did.
    job_id: Mapped[str | None] = mapped_column(ForeignKey("jobs.id"))
    nominal_eas: Mapped[float | None] = mapped_column(Float)
    rollout_id: Mapped[int | None] = mapped_column(ForeignKey("rollouts.id"))
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)


class SubmissionRow(Base):
    __tablename__ = "submissions"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(ForeignKey("participants.id"), unique=True)
    policy_id: Mapped[int] = mapped_column(ForeignKey("policies.id"))
    #: The trial chosen (a history entry) and its position in the history, 1-based.
    history_entry_id: Mapped[int | None] = mapped_column(ForeignKey("history_entries.id"))
    trial: Mapped[int | None] = mapped_column(Integer)
    submitted_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
    #: The evaluation started on submit, and the bonus it earned.
    evaluation_job_id: Mapped[str | None] = mapped_column(ForeignKey("jobs.id"))
    bonus_eas: Mapped[float | None] = mapped_column(Float)
    bonus: Mapped[float | None] = mapped_column(Float)
    evaluated_at: Mapped[datetime | None] = mapped_column(UtcDateTime)


class EventRow(Base):
    """One thing a participant did (or the protocol did to them), with its time."""

    __tablename__ = "events"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(ForeignKey("participants.id"), index=True)
    kind: Mapped[str] = mapped_column(String(40))
    detail: Mapped[dict[str, Any]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)


class SurveyResponseRow(Base):
    __tablename__ = "survey_responses"
    #: One response per form per participant: a second send is refused, never a second row.
    __table_args__ = (Index("uq_survey_responses_participant_form", "participant_id", "form",
                            unique=True),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(ForeignKey("participants.id"))
    form: Mapped[str] = mapped_column(String(20))
    answers: Mapped[dict[str, Any]] = mapped_column(JSON)
    scores: Mapped[dict[str, float]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)


class PracticeAttemptRow(Base):
    __tablename__ = "practice_attempts"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    participant_id: Mapped[int] = mapped_column(ForeignKey("participants.id"), index=True)
    track_seed: Mapped[int] = mapped_column(BigInteger)
    progress: Mapped[float] = mapped_column(Float)
    average_speed: Mapped[float] = mapped_column(Float)
    steps: Mapped[int] = mapped_column(Integer)
    passed: Mapped[bool] = mapped_column(Boolean)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)


class AuditRow(Base):
    """Who did what to which record, and when: experimenters' deletions land here."""

    __tablename__ = "audit_log"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    actor: Mapped[str] = mapped_column(String(200))
    action: Mapped[str] = mapped_column(String(50))
    target_type: Mapped[str] = mapped_column(String(50))
    target_id: Mapped[str] = mapped_column(String(64))
    reason: Mapped[str] = mapped_column(Text, default="")
    #: The record's metadata as it was before the action.
    snapshot: Mapped[dict[str, Any]] = mapped_column(JSON)
    created_at: Mapped[datetime] = mapped_column(UtcDateTime, default=utcnow)
