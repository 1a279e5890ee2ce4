"""Engines and sessions: one place that knows the differences between SQLite and PostgreSQL.

URLs are normalised (`postgres://` and `postgresql://` use the psycopg 3 driver). SQLite gets
foreign keys, WAL and a busy timeout, and every writing transaction starts with `BEGIN
IMMEDIATE`: the store's read-then-write transactions would otherwise fail with "database is
locked" when two requests upgrade their read locks at once, whereas an immediate lock simply waits
its turn.

Read-only transactions (`read_only_engine`) skip that lock: under WAL a reader sees a consistent
snapshot and neither waits for a writer nor makes one wait, so a page full of participants
reading their state is not queued behind one upload. They are read-only for real (SQLite's
`query_only`, PostgreSQL's `READ ONLY`): a write inside one fails instead of racing for the lock.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from sqlalchemy import Engine, create_engine, event
from sqlalchemy.engine import make_url
from sqlalchemy.orm import Session, sessionmaker

#: The execution option that marks an engine's transactions read-only (see `read_only_engine`).
READ_ONLY = "interpret_read_only"


def normalise_url(url: str) -> str:
    """The SQLAlchemy URL for `url`, with the psycopg 3 driver for PostgreSQL."""
    if url.startswith("postgres://"):
        url = "postgresql://" + url[len("postgres://"):]
    if url.startswith("postgresql://"):
        url = "postgresql+psycopg://" + url[len("postgresql://"):]
    return url


def is_sqlite(url: str) -> bool:
    return make_url(normalise_url(url)).get_backend_name() == "sqlite"


def _configure_sqlite(engine: Engine) -> None:
    @event.listens_for(engine, "connect")
    def _on_connect(dbapi_connection: Any, _record: Any) -> None:
        # Let SQLAlchemy's "begin" event emit BEGIN itself (the pysqlite recipe).
        dbapi_connection.isolation_level = None
        cursor = dbapi_connection.cursor()
        cursor.execute("PRAGMA foreign_keys=ON")
        cursor.execute("PRAGMA busy_timeout=30000")
        cursor.execute("PRAGMA journal_mode=WAL")
        cursor.close()

    @event.listens_for(engine, "begin")
    def _on_begin(connection: Any) -> None:
        if connection.get_execution_options().get(READ_ONLY):
            # A deferred BEGIN takes no lock until the first read, and then only a snapshot.
            connection.exec_driver_sql("BEGIN")
            connection.exec_driver_sql("PRAGMA query_only = ON")
        else:
            connection.exec_driver_sql("PRAGMA query_only = OFF")
            connection.exec_driver_sql("BEGIN IMMEDIATE")


def make_engine(url: str, **kwargs: Any) -> Engine:
    """An engine for `url` (SQLite file or memory, or PostgreSQL)."""
    url = normalise_url(url)
    if is_sqlite(url):
        engine = create_engine(url, connect_args={"check_same_thread": False, "timeout": 30},
                               **kwargs)
        _configure_sqlite(engine)
        return engine
    return create_engine(url, pool_pre_ping=True, **kwargs)


def read_only_engine(engine: Engine) -> Engine:
    """`engine` (same pool) whose transactions only read: no write lock on SQLite."""
    if engine.dialect.name == "postgresql":
        return engine.execution_options(**{READ_ONLY: True, "postgresql_readonly": True})
    return engine.execution_options(**{READ_ONLY: True})


def make_sessionmaker(engine: Engine) -> sessionmaker[Session]:
    # expire_on_commit=False: routes serialise records after the commit.
    return sessionmaker(engine, expire_on_commit=False)


@contextmanager
def transaction(factory: sessionmaker[Session]) -> Iterator[Session]:
    """A session whose work commits on success and rolls back entirely on any error."""
    with factory() as session, session.begin():
        yield session
