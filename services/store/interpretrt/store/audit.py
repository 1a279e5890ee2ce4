"""Writing the audit log: who did what to which record, with the record as it was."""

from __future__ import annotations

from typing import Any

from sqlalchemy.orm import Session

from interpretrt.store.models import AuditRow


def record(session: Session, *, actor: str, action: str, target_type: str, target_id: object,
           reason: str, snapshot: dict[str, Any]) -> AuditRow:
    """Add an audit entry in the caller's transaction (it commits or rolls back with the act)."""
    row = AuditRow(actor=actor, action=action, target_type=target_type,
                   target_id=str(target_id), reason=reason, snapshot=snapshot)
    session.add(row)
    session.flush()
    return row
