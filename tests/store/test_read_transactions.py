"""`Database.read()` on each backend, on a migrated database: a read-only transaction that sees
only committed rows, is refused any write, and (on SQLite) never waits for a writer's lock."""

from __future__ import annotations

import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from sqlalchemy import func, select
from sqlalchemy.exc import DBAPIError

from interpretrt.store.database import make_engine
from interpretrt.store.deps import Database
from interpretrt.store.migrate import upgrade
from interpretrt.store.models import StudyRow
from tests.store.databases import fresh_database


@pytest.fixture
def db(backend: str, tmp_path: Path) -> Iterator[Database]:
    with fresh_database(backend, tmp_path) as url:
        upgrade(url)
        engine = make_engine(url)
        try:
            yield Database.open(engine)
        finally:
            engine.dispose()


def _study(name: str) -> StudyRow:
    return StudyRow(name=name, description="", assignment="blocked", block_size=4, min_tests=4,
                    seed=1, enrolled=0)


def _count(db: Database) -> int:
    with db.read() as session:
        return int(session.scalar(select(func.count()).select_from(StudyRow)) or 0)


def test_a_read_transaction_refuses_writes(db: Database) -> None:
    with pytest.raises(DBAPIError, match="(?i)read.?only"), db.read() as session:
        session.add(_study(f"refused-{uuid.uuid4().hex[:6]}"))
        session.flush()
    assert _count(db) == 0
    # The same pooled connections write again in an ordinary transaction afterwards.
    for _ in range(3):
        with db.transaction() as session:
            session.add(_study(f"written-{uuid.uuid4().hex[:6]}"))
        _count(db)
    assert _count(db) == 3


def test_a_read_sees_committed_rows_while_a_writer_holds_its_transaction(db: Database) -> None:
    with db.transaction() as session:
        session.add(_study("committed"))
    with db.transaction() as writer:
        writer.add(_study("pending"))
        writer.flush()  # the writer holds the write lock (SQLite: BEGIN IMMEDIATE) from here
        # A reader that needed that lock would wait out the busy timeout and fail instead.
        with db.read() as reader:
            names = reader.scalars(select(StudyRow.name)).all()
        assert names == ["committed"]
    assert _count(db) == 2
