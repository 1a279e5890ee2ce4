"""One train-and-test in flight per participant.

A partial unique index on `jobs.participant_id` over queued and running train-and-test jobs, so
that two submits at the same instant cannot both start a chain (the gateway's check alone raced).

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-12 17:00:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002"
down_revision: str | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

ACTIVE_TRAIN_AND_TEST = sa.text("kind = 'train_and_test' AND state IN ('queued', 'running')")


def upgrade() -> None:
    with op.batch_alter_table("jobs", schema=None) as batch_op:
        batch_op.create_index("uq_jobs_one_active_train_and_test", ["participant_id"],
                              unique=True, sqlite_where=ACTIVE_TRAIN_AND_TEST,
                              postgresql_where=ACTIVE_TRAIN_AND_TEST)


def downgrade() -> None:
    with op.batch_alter_table("jobs", schema=None) as batch_op:
        batch_op.drop_index("uq_jobs_one_active_train_and_test")
