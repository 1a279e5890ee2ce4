"""Migration 0003 on a database the stalled-worker race already wrote twice into, on each
backend: the doubled rows are merged (history pointing at the first rollout) and the unique keys
hold afterwards."""

from __future__ import annotations

from collections.abc import Iterator
from datetime import UTC, datetime

import pytest
from sqlalchemy import Engine, func, select, text
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import Session

from interpretrt.store.database import make_engine
from interpretrt.store.migrate import upgrade
from interpretrt.store.models import PolicyRow, RolloutRow

NOW = datetime(2026, 12, 1, 12, 0, tzinfo=UTC)


@pytest.fixture(scope="module")
def engine(database_url: str) -> Iterator[Engine]:
    engine = make_engine(database_url)
    yield engine
    engine.dispose()


def _policy(participant_id: int, job_id: str) -> PolicyRow:
    return PolicyRow(participant_id=participant_id, job_id=job_id, kind="mlp", instructions=[],
                     demonstration_ids=[], loss_curve=[], weights=b"w", weights_bytes=1,
                     created_at=NOW)


def _rollout(policy: PolicyRow, job_id: str) -> RolloutRow:
    return RolloutRow(policy_id=policy.id, participant_id=policy.participant_id, job_id=job_id,
                      purpose="train_and_test", track_seed=1, start={}, metrics={}, eas=30.0,
                      created_at=NOW)


def _doubled_rows(session: Session) -> tuple[int, int, int]:
    """What the race left: two policies of one train job, two rollouts of one test job and two
    history entries of one policy (the second pointing at the second rollout)."""
    # Studies and participants gained columns after 0002: write them as 0002 had them.
    at = NOW.replace(tzinfo=None)
    study_id = session.execute(text(
        "INSERT INTO studies (name, description, assignment, block_size, min_tests, seed, "
        "enrolled, created_at) VALUES ('doubled', '', 'blocked', 4, 4, 1, 0, :t) RETURNING id"),
        {"t": at}).scalar_one()
    person_id = session.execute(text(
        "INSERT INTO participants (study_id, join_code, condition, created_at) "
        "VALUES (:s, 'AAAA-BBBB', 'baseline', :t) RETURNING id"),
        {"s": study_id, "t": at}).scalar_one()
    for job_id, kind in (("c-train", "train"), ("c-test", "rollout")):  # jobs too (0005)
        session.execute(text(
            "INSERT INTO jobs (id, kind, state, payload, stage_timings, retryable, progress, "
            "attempts, max_attempts, lease_seconds, resends, created_at, queued_at) VALUES "
            "(:id, :kind, 'succeeded', '{}', '{}', false, 0.0, 0, 3, 10.0, 0, :t, :t)"),
            {"id": job_id, "kind": kind, "t": at})
    policies = [_policy(person_id, "c-train") for _ in range(2)]
    session.add_all(policies)
    session.flush()
    rollouts = [_rollout(policies[0], "c-test") for _ in range(2)]
    session.add_all(rollouts)
    session.flush()
    for rollout in rollouts:
        session.execute(text(
            "INSERT INTO history_entries (participant_id, policy_id, nominal_eas, rollout_id, "
            "created_at) VALUES (:p, :policy, 30.0, :r, :t)"),
            {"p": person_id, "policy": policies[0].id, "r": rollout.id, "t": NOW.replace(
                tzinfo=None)})
    return policies[0].id, policies[1].id, rollouts[0].id


def test_upgrade_merges_doubled_results(database_url: str, engine: Engine) -> None:
    upgrade(database_url, revision="0002")
    with Session(engine) as session, session.begin():
        first_policy, second_policy, first_rollout = _doubled_rows(session)
    upgrade(database_url)
    with engine.connect() as connection:
        rollouts = connection.execute(text("SELECT id FROM rollouts")).scalars().all()
        history = connection.execute(text(
            "SELECT policy_id, rollout_id, job_id FROM history_entries")).all()
        policies = dict(connection.execute(text("SELECT id, job_id FROM policies")).all())
    assert rollouts == [first_rollout]
    assert [tuple(row) for row in history] == [(first_policy, first_rollout, None)]
    assert policies == {first_policy: "c-train", second_policy: None}


def test_the_keys_hold_after_the_upgrade(engine: Engine) -> None:
    with Session(engine) as session:
        policy = session.get(PolicyRow, session.scalar(select(func.min(PolicyRow.id))))
        assert policy is not None
        session.add(_rollout(policy, "c-test"))
        with pytest.raises(IntegrityError):
            session.flush()
        session.rollback()
