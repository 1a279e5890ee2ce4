"""One result per job: unique keys for the rows a train-and-test writes.

A policy per train job (`policies.job_id`), a rollout per (job, purpose), a history entry per
policy, and the job that added a history entry (`history_entries.job_id`). A stage that is
retried, or a worker that stalled past its lease and resumed, then gets the existing row back
instead of writing a second one.

Rows that the old race already doubled are merged first, so the unique indexes can be built: the
first rollout of a (job, purpose) is kept and history entries pointing at a later copy point at
it, the first history entry of a policy is kept, and a later policy of the same job keeps its
row but loses its `job_id` (rollouts, history and submissions may reference it).

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-17 09:00:00
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

MERGE_DUPLICATES = (
    # history entries of a doubled rollout point at the first copy
    "UPDATE history_entries SET rollout_id = ("
    " SELECT MIN(k.id) FROM rollouts k, rollouts r WHERE r.id = history_entries.rollout_id"
    " AND k.job_id = r.job_id AND k.purpose = r.purpose)"
    " WHERE rollout_id IN (SELECT id FROM rollouts WHERE job_id IS NOT NULL)",
    "DELETE FROM rollouts WHERE job_id IS NOT NULL AND id NOT IN ("
    " SELECT MIN(id) FROM rollouts WHERE job_id IS NOT NULL GROUP BY job_id, purpose)",
    "DELETE FROM history_entries WHERE id NOT IN ("
    " SELECT MIN(id) FROM history_entries GROUP BY policy_id)",
    "UPDATE policies SET job_id = NULL WHERE job_id IS NOT NULL AND id NOT IN ("
    " SELECT MIN(id) FROM policies WHERE job_id IS NOT NULL GROUP BY job_id)",
)


def upgrade() -> None:
    for statement in MERGE_DUPLICATES:
        op.execute(sa.text(statement))
    with op.batch_alter_table("policies", schema=None) as batch_op:
        batch_op.create_index("uq_policies_job_id", ["job_id"], unique=True)
    with op.batch_alter_table("rollouts", schema=None) as batch_op:
        batch_op.create_index("uq_rollouts_job_id_purpose", ["job_id", "purpose"], unique=True)
    with op.batch_alter_table("history_entries", schema=None) as batch_op:
        batch_op.add_column(sa.Column("job_id", sa.String(length=64), nullable=True))
        batch_op.create_foreign_key(batch_op.f("fk_history_entries_job_id_jobs"), "jobs",
                                    ["job_id"], ["id"])
        batch_op.create_index("uq_history_entries_policy_id", ["policy_id"], unique=True)


def downgrade() -> None:
    with op.batch_alter_table("history_entries", schema=None) as batch_op:
        batch_op.drop_index("uq_history_entries_policy_id")
        batch_op.drop_constraint(batch_op.f("fk_history_entries_job_id_jobs"),
                                 type_="foreignkey")
        batch_op.drop_column("job_id")
    with op.batch_alter_table("rollouts", schema=None) as batch_op:
        batch_op.drop_index("uq_rollouts_job_id_purpose")
    with op.batch_alter_table("policies", schema=None) as batch_op:
        batch_op.drop_index("uq_policies_job_id")
