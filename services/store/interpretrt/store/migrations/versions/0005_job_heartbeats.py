"""Job heartbeats: a short window that a claim's worker renews every few seconds.

A claim may ask for a heartbeat window (`heartbeat_seconds`); every progress report or heartbeat
moves `heartbeat_deadline` that far ahead. A running job past it is as lost as one past its
lease, so a dead worker is noticed after a few missed beats instead of a whole lease. Existing
jobs keep NULL in both: their claims have only the lease, as before.

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-18 09:00:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0005"
down_revision: str | None = "0004"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("jobs", schema=None) as batch_op:
        batch_op.add_column(sa.Column("heartbeat_seconds", sa.Float(), nullable=True))
        batch_op.add_column(sa.Column("heartbeat_deadline", sa.DateTime(), nullable=True))


def downgrade() -> None:
    with op.batch_alter_table("jobs", schema=None) as batch_op:
        batch_op.drop_column("heartbeat_deadline")
        batch_op.drop_column("heartbeat_seconds")
