"""Migrations and models: `upgrade head` on an empty database of each backend builds exactly the
schema the models describe, `downgrade base` removes it, and the models round-trip their types."""

from __future__ import annotations

from collections.abc import Iterator
from datetime import UTC, datetime

import pytest
from alembic import command
from alembic.autogenerate import compare_metadata
from alembic.runtime.migration import MigrationContext
from sqlalchemy import Engine, inspect, select
from sqlalchemy.orm import Session

from interpretrt.store.database import make_engine
from interpretrt.store.migrate import alembic_config, current_revision, head_revision, upgrade
from interpretrt.store.models import Base, JobRow, StudyRow


@pytest.fixture(scope="module")
def engine(database_url: str) -> Iterator[Engine]:
    engine = make_engine(database_url)
    yield engine
    engine.dispose()


def test_upgrade_head_builds_the_models_schema(database_url: str, engine: Engine) -> None:
    assert current_revision(engine) is None
    upgrade(database_url)
    assert current_revision(engine) == head_revision()
    with engine.connect() as connection:
        diff = compare_metadata(MigrationContext.configure(connection), Base.metadata)
    assert diff == [], f"the migrations and the models differ: {diff}"


def test_downgrade_base_then_upgrade_again(database_url: str, engine: Engine) -> None:
    command.downgrade(alembic_config(database_url), "base")
    assert set(inspect(engine).get_table_names()) <= {"alembic_version"}
    upgrade(database_url)
    assert set(Base.metadata.tables) <= set(inspect(engine).get_table_names())


@pytest.fixture
def session(engine: Engine) -> Iterator[Session]:
    """A session inside a transaction that is rolled back after the test."""
    with engine.connect() as connection:
        transaction = connection.begin()
        with Session(bind=connection, join_transaction_mode="create_savepoint") as session:
            yield session
        transaction.rollback()


def test_times_come_back_as_aware_utc(session: Session) -> None:
    moment = datetime(2026, 5, 1, 12, 30, 15, 123456, tzinfo=UTC)
    session.add(StudyRow(name="times", assignment="blocked", block_size=4, min_tests=4, seed=1,
                         enrolled=0, created_at=moment))
    session.flush()
    session.expire_all()
    row = session.scalars(select(StudyRow).where(StudyRow.name == "times")).one()
    assert row.created_at == moment and row.created_at.tzinfo is not None


def test_rolled_back_rows_are_gone(session: Session) -> None:
    assert session.scalar(select(StudyRow).where(StudyRow.name == "times")) is None


def test_job_json_columns_round_trip(session: Session) -> None:
    now = datetime.now(UTC)
    session.add(JobRow(id="job-json-1", kind="train", state="queued", payload={"a": [1, 2]},
                       stage_timings={"train": 1.5}, max_attempts=3, lease_seconds=10.0,
                       created_at=now, queued_at=now))
    session.flush()
    session.expire_all()
    row = session.get(JobRow, "job-json-1")
    assert row is not None and row.payload == {"a": [1, 2]} and row.stage_timings == {"train": 1.5}
