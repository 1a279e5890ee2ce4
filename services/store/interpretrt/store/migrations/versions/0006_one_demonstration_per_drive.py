"""One demonstration per recorded drive: `demonstrations.drive_key`, unique when set.

A live drive's recording can reach the store by two roads: the gateway stores it when the
simulator reports it, and the simulator stores it itself when the gateway is gone (its socket
closed without a stop). Both send the simulator's id of the recording as `drive_key`; the second
write gets the first row back instead of a copy. Uploads and older rows keep NULL, which the
unique index does not constrain (on SQLite and PostgreSQL alike).

Revision ID: 0006
Revises: 0005
Create Date: 2026-12-18 10:00:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0006"
down_revision: str | None = "0005"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table("demonstrations", schema=None) as batch_op:
        batch_op.add_column(sa.Column("drive_key", sa.String(length=64), nullable=True))
        batch_op.create_index("uq_demonstrations_drive_key", ["drive_key"], unique=True)


def downgrade() -> None:
    with op.batch_alter_table("demonstrations", schema=None) as batch_op:
        batch_op.drop_index("uq_demonstrations_drive_key")
        batch_op.drop_column("drive_key")
