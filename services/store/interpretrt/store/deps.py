"""The request dependencies of the store's routes, declared once as typed aliases.

`DbDep` is the database handle: routes open one `db.transaction()` per request, so a request's
writes commit together before the response leaves or roll back together on any error; routes that
only read open `db.read()` instead, which never waits for a writer's lock.
`require_token` guards every route but `/health` with the shared internal token.

The dependencies are `async def` although they do no I/O: FastAPI runs a plain `def` dependency
in its thread pool, a thread hop per dependency per request for a few attribute reads.
"""

from __future__ import annotations

import hmac
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Annotated, Any, TypeVar

from fastapi import Depends, Path, Query, Request
from sqlalchemy import Engine, and_, select
from sqlalchemy.orm import Session, sessionmaker

from interpretrt.store.database import make_sessionmaker, read_only_engine
from interpretrt.store.models import ParticipantRow
from interpretrt.store.settings import StoreSettings
from interpretrt.store_api import schemas as s
from interpretrt.store_api.client import TOKEN_HEADER
from interpretrt.store_api.errors import NotFound, Unauthorized

RowT = TypeVar("RowT")


@dataclass
class Database:
    engine: Engine
    sessions: sessionmaker[Session]
    #: Sessions on `read_only_engine(engine)`: the same pool, read-only transactions.
    readers: sessionmaker[Session]

    @classmethod
    def open(cls, engine: Engine) -> Database:
        return cls(engine, make_sessionmaker(engine), make_sessionmaker(read_only_engine(engine)))

    @contextmanager
    def transaction(self) -> Iterator[Session]:
        with self.sessions() as session, session.begin():
            yield session

    @contextmanager
    def read(self) -> Iterator[Session]:
        """A read-only transaction: one consistent snapshot, no write lock; writing fails."""
        with self.readers() as session, session.begin():
            yield session


async def get_db(request: Request) -> Database:
    return request.app.state.db


async def get_settings(request: Request) -> StoreSettings:
    return request.app.state.settings


DbDep = Annotated[Database, Depends(get_db)]
SettingsDep = Annotated[StoreSettings, Depends(get_settings)]
#: A row id in a path: an id the columns cannot hold is a 422 here, never a database error.
IdPath = Annotated[int, Path(ge=1, le=s.MAX_ROW_ID)]
#: A job id in a path: what `JobCreate.id` allows (NUL, `?` or 200 characters never reach SQL).
JobIdPath = Annotated[str, Path(min_length=1, max_length=s.MAX_JOB_ID_CHARS,
                                pattern=s.JOB_ID_PATTERN)]


@dataclass(frozen=True)
class Page:
    """One page of a list, by keyset: the items after the id `after`, at most `limit` of them.

    A keyset, not an offset: a row added while a client pages through a list never shifts the
    pages it has not read yet, and the database reads only the page (the id is the primary key).
    """

    limit: int | None = None
    after: int | None = None

    def where(self, id_column: Any, newest_first: bool = False) -> tuple[Any, ...]:
        if self.after is None:
            return ()
        return (id_column < self.after,) if newest_first else (id_column > self.after,)


async def get_page(limit: Annotated[int | None, Query(ge=1, le=s.MAX_PAGE_ITEMS)] = None,
                   after: Annotated[int | None, Query(ge=0, le=s.MAX_ROW_ID)] = None) -> Page:
    return Page(limit, after)


PageDep = Annotated[Page, Depends(get_page)]


async def require_token(request: Request) -> None:
    expected: str = request.app.state.settings.token.get_secret_value()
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


def rows_of_participant(session: Session, participant_id: int, model: Any, *where: Any,
                        order_by: tuple[Any, ...], limit: int | None = None) -> list[Any]:
    """The participant's rows of `model` matching `where`, in one statement that also checks
    the participant exists (`NotFound` if not): a listing is one query, not two."""
    rows = session.execute(
        select(ParticipantRow.id, model)
        .outerjoin(model, and_(model.participant_id == ParticipantRow.id, *where))
        .where(ParticipantRow.id == participant_id).order_by(*order_by).limit(limit)).all()
    if not rows:
        raise NotFound(f"no participant with id {participant_id}", code="participant_not_found")
    return [row[1] for row in rows if row[1] is not None]
