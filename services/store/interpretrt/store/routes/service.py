"""The service's own routes: `/health` (open, for healthchecks) and the audit log."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, Query
from sqlalchemy import select, text

from interpretrt.store.deps import DbDep, Page, require_token
from interpretrt.store.migrate import current_revision
from interpretrt.store.models import AuditRow
from interpretrt.store.views import audit_view
from interpretrt.store_api import schemas as s

health_router = APIRouter()
router = APIRouter(dependencies=[Depends(require_token)])


@health_router.get("/health")
def health(db: DbDep) -> s.Health:
    with db.engine.connect() as connection:
        connection.execute(text("SELECT 1"))
    return s.Health(status="ok", database=db.engine.dialect.name,
                    revision=current_revision(db.engine))


@router.get("/audit")
def audit_log(db: DbDep, limit: Annotated[int, Query(ge=1, le=s.MAX_PAGE_ITEMS)] = 100,
              after: Annotated[int | None, Query(ge=0, le=s.MAX_ROW_ID)] = None,
              target_type: Annotated[str | None, Query(max_length=50, pattern=r"^[a-z_]+$")]
              = None) -> list[s.AuditEntry]:
    """The newest entries first; `after` is the id of the last entry of the previous page."""
    query = select(AuditRow).where(*Page(limit, after).where(AuditRow.id, newest_first=True))
    if target_type is not None:
        query = query.where(AuditRow.target_type == target_type)
    with db.read() as session:
        rows = session.scalars(query.order_by(AuditRow.id.desc()).limit(limit))
        return [audit_view(row) for row in rows]
