"""The request dependencies of the store's routes, declared once as typed aliases.

`DbDep` is the database handle: routes open one `db.transaction()` per request, so a request's
writes commit together before the response leaves or roll back together on any error.
`require_token` guards every route but `/health` with the shared internal token.
"""

from __future__ import annotations

import hmac
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Annotated, TypeVar

from fastapi import Depends, Request
from sqlalchemy import Engine
from sqlalchemy.orm import Session, sessionmaker

from interpretrt.store.client import TOKEN_HEADER
from interpretrt.store.errors import NotFound, Unauthorized
from interpretrt.store.settings import StoreSettings

RowT = TypeVar("RowT")


@dataclass
class Database:
    engine: Engine
    sessions: sessionmaker[Session]

    @contextmanager
    def transaction(self) -> Iterator[Session]:
        with self.sessions() as session, session.begin():
            yield session


def get_db(request: Request) -> Database:
    return request.app.state.db


def get_settings(request: Request) -> StoreSettings:
    return request.app.state.settings


DbDep = Annotated[Database, Depends(get_db)]
SettingsDep = Annotated[StoreSettings, Depends(get_settings)]


def require_token(request: Request) -> None:
    expected: str = request.app.state.settings.token
    sent = request.headers.get(TOKEN_HEADER)
    if sent is None:
        raise Unauthorized(f"send the store's internal token in the {TOKEN_HEADER} header")
    if not hmac.compare_digest(sent.encode(), expected.encode()):
        raise Unauthorized(f"the {TOKEN_HEADER} header does not match INTERPRET_STORE_TOKEN")


def get_or_404(session: Session, model: type[RowT], row_id: object, what: str) -> RowT:
    row = session.get(model, row_id)
    if row is None:
        raise NotFound(f"no {what} with id {row_id}", code=f"{what.replace(' ', '_')}_not_found")
    return row
