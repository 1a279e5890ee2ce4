"""The study protocol: stages, surveys, practice attempts, the event log, the final submission's
trial and bonus, and what a participant decided about each drive.

A study's `protocol` holds its settings (None: teaching only). A participant's `stage` says
where they stand; existing participants are at `teaching` (or `done` once they submitted).
Demonstrations learn `discarded`, `interrupted` and a `note`; submissions the chosen trial and
the evaluation's bonus.

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-17 11:00:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0004"
down_revision: str | None = "0003"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("studies", schema=None) as batch_op:
        batch_op.add_column(sa.Column("protocol", sa.JSON(), nullable=True))
    with op.batch_alter_table("participants", schema=None) as batch_op:
        batch_op.add_column(sa.Column("stage", sa.String(length=20), nullable=False,
                                      server_default="teaching"))
        batch_op.add_column(sa.Column("stage_entered_at", sa.DateTime(), nullable=True))
        batch_op.add_column(sa.Column("withdrawn_at", sa.DateTime(), nullable=True))
        batch_op.add_column(sa.Column("withdrawal_reason", sa.Text(), nullable=False,
                                      server_default=""))
    op.execute(sa.text("UPDATE participants SET stage = 'done' WHERE id IN "
                       "(SELECT participant_id FROM submissions)"))
    with op.batch_alter_table("demonstrations", schema=None) as batch_op:
        batch_op.add_column(sa.Column("discarded", sa.Boolean(), nullable=False,
                                      server_default=sa.text("false")))
        batch_op.add_column(sa.Column("interrupted", sa.Boolean(), nullable=False,
                                      server_default=sa.text("false")))
        batch_op.add_column(sa.Column("note", sa.Text(), nullable=False, server_default=""))
    with op.batch_alter_table("submissions", schema=None) as batch_op:
        batch_op.add_column(sa.Column("history_entry_id", sa.Integer(), nullable=True))
        batch_op.add_column(sa.Column("trial", sa.Integer(), nullable=True))
        batch_op.add_column(sa.Column("evaluation_job_id", sa.String(length=64), nullable=True))
        batch_op.add_column(sa.Column("bonus_eas", sa.Float(), nullable=True))
        batch_op.add_column(sa.Column("bonus", sa.Float(), nullable=True))
        batch_op.add_column(sa.Column("evaluated_at", sa.DateTime(), nullable=True))
        batch_op.create_foreign_key(batch_op.f("fk_submissions_history_entry_id_history_entries"),
                                    "history_entries", ["history_entry_id"], ["id"])
        batch_op.create_foreign_key(batch_op.f("fk_submissions_evaluation_job_id_jobs"), "jobs",
                                    ["evaluation_job_id"], ["id"])
    op.create_table(
        "events",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("participant_id", sa.Integer(), nullable=False),
        sa.Column("kind", sa.String(length=40), nullable=False),
        sa.Column("detail", sa.JSON(), nullable=False),
        sa.Column("created_at", sa.DateTime(), nullable=False),
        sa.ForeignKeyConstraint(["participant_id"], ["participants.id"],
                                name=op.f("fk_events_participant_id_participants")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_events")),
    )
    op.create_index(op.f("ix_events_participant_id"), "events", ["participant_id"])
    op.create_table(
        "survey_responses",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("participant_id", sa.Integer(), nullable=False),
        sa.Column("form", sa.String(length=20), nullable=False),
        sa.Column("answers", sa.JSON(), nullable=False),
        sa.Column("scores", sa.JSON(), nullable=False),
        sa.Column("created_at", sa.DateTime(), nullable=False),
        sa.ForeignKeyConstraint(["participant_id"], ["participants.id"],
                                name=op.f("fk_survey_responses_participant_id_participants")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_survey_responses")),
    )
    op.create_index("uq_survey_responses_participant_form", "survey_responses",
                    ["participant_id", "form"], unique=True)
    op.create_table(
        "practice_attempts",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("participant_id", sa.Integer(), nullable=False),
        sa.Column("track_seed", sa.BigInteger(), nullable=False),
        sa.Column("progress", sa.Float(), nullable=False),
        sa.Column("average_speed", sa.Float(), nullable=False),
        sa.Column("steps", sa.Integer(), nullable=False),
        sa.Column("passed", sa.Boolean(), nullable=False),
        sa.Column("created_at", sa.DateTime(), nullable=False),
        sa.ForeignKeyConstraint(["participant_id"], ["participants.id"],
                                name=op.f("fk_practice_attempts_participant_id_participants")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_practice_attempts")),
    )
    op.create_index(op.f("ix_practice_attempts_participant_id"), "practice_attempts",
                    ["participant_id"])


def downgrade() -> None:
    op.drop_index(op.f("ix_practice_attempts_participant_id"), table_name="practice_attempts")
    op.drop_table("practice_attempts")
    op.drop_index("uq_survey_responses_participant_form", table_name="survey_responses")
    op.drop_table("survey_responses")
    op.drop_index(op.f("ix_events_participant_id"), table_name="events")
    op.drop_table("events")
    with op.batch_alter_table("submissions", schema=None) as batch_op:
        batch_op.drop_constraint(batch_op.f("fk_submissions_evaluation_job_id_jobs"),
                                 type_="foreignkey")
        batch_op.drop_constraint(batch_op.f("fk_submissions_history_entry_id_history_entries"),
                                 type_="foreignkey")
        for column in ("evaluated_at", "bonus", "bonus_eas", "evaluation_job_id", "trial",
                       "history_entry_id"):
            batch_op.drop_column(column)
    with op.batch_alter_table("demonstrations", schema=None) as batch_op:
        for column in ("note", "interrupted", "discarded"):
            batch_op.drop_column(column)
    with op.batch_alter_table("participants", schema=None) as batch_op:
        for column in ("withdrawal_reason", "withdrawn_at", "stage_entered_at", "stage"):
            batch_op.drop_column(column)
    with op.batch_alter_table("studies", schema=None) as batch_op:
        batch_op.drop_column("protocol")
