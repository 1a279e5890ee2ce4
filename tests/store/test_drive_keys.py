"""A live drive stored twice (by the gateway and by the simulator after a gateway crash) is one
demonstration: the second write under the same `drive_key` gets the first row back, on each
backend, also when both arrive at the same instant; and migration 0006 adds the key to a
database that already holds demonstrations."""

from __future__ import annotations

import uuid
from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest
from sqlalchemy import create_engine, text
from sqlalchemy.exc import IntegrityError

from interpretrt.store.migrate import upgrade
from interpretrt.store_api.client import TOKEN_HEADER, StoreClient
from interpretrt.store_api.errors import Conflict, InvalidInput
from tests.store import payloads
from tests.store.databases import fresh_database
from tests.store.servers import StoreServer


@pytest.fixture
def participant_id(client: StoreClient) -> int:
    study = client.create_study(f"drive-keys-{uuid.uuid4().hex[:8]}")
    return client.create_participant(study.id, condition="interpret").id


def test_the_same_drive_stored_twice_is_one_demonstration(client: StoreClient,
                                                          participant_id: int) -> None:
    npz = payloads.demonstration(steps=30).to_npz()
    key = uuid.uuid4().hex
    first = client.add_demonstration(participant_id, npz, used=False, interrupted=True,
                                     note="cut off", drive_key=key)
    again = client.add_demonstration(participant_id, npz, used=True, drive_key=key)
    assert again == first  # the first write's flags stand
    assert [d.id for d in client.list_demonstrations(participant_id)] == [first.id]
    stored = [e for e in client.list_events(participant_id) if e.kind == "demonstration_stored"]
    assert len(stored) == 1


def test_the_second_write_answers_200(server: StoreServer, token: str, client: StoreClient,
                                      participant_id: int) -> None:
    key = uuid.uuid4().hex
    files = {"demonstration": ("d.npz", payloads.demonstration().to_npz(),
                               "application/octet-stream")}
    url = f"{server.url}/participants/{participant_id}/demonstrations"
    codes = [httpx.post(url, files=files, data={"drive_key": key},
                        headers={TOKEN_HEADER: token}).status_code for _ in range(2)]
    assert codes == [201, 200]


def test_simultaneous_writes_of_one_drive_make_one_row(client: StoreClient,
                                                       participant_id: int) -> None:
    npz = payloads.demonstration(steps=25).to_npz()
    key = uuid.uuid4().hex
    with ThreadPoolExecutor(6) as pool:
        results = list(pool.map(lambda _: client.add_demonstration(
            participant_id, npz, interrupted=True, drive_key=key), range(6)))
    assert len({r.id for r in results}) == 1
    assert len(client.list_demonstrations(participant_id)) == 1


def test_a_drive_key_of_another_participant_is_refused(client: StoreClient,
                                                       participant_id: int) -> None:
    other = client.create_participant(client.get_participant(participant_id).study_id).id
    key = uuid.uuid4().hex
    npz = payloads.demonstration().to_npz()
    client.add_demonstration(participant_id, npz, drive_key=key)
    with pytest.raises(Conflict) as refused:
        client.add_demonstration(other, npz, drive_key=key)
    assert refused.value.code == "drive_key_taken"
    assert client.list_demonstrations(other) == []


def test_uploads_without_a_key_stay_separate(client: StoreClient, participant_id: int) -> None:
    npz = payloads.demonstration().to_npz()
    client.add_demonstration(participant_id, npz)
    client.add_demonstration(participant_id, npz)
    assert len(client.list_demonstrations(participant_id)) == 2


@pytest.mark.parametrize("key", ["a/b", "x" * 65, "key with spaces"])
def test_a_malformed_drive_key_is_refused(client: StoreClient, participant_id: int,
                                          key: str) -> None:
    with pytest.raises(InvalidInput) as refused:
        client.add_demonstration(participant_id, payloads.demonstration().to_npz(),
                                 drive_key=key)
    assert refused.value.code == "invalid_drive_key" and "drive_key" in refused.value.message
    assert client.list_demonstrations(participant_id) == []


def test_migration_0006_keeps_old_demonstrations_and_enforces_the_key(
        backend: str, tmp_path_factory: pytest.TempPathFactory) -> None:
    # A database of its own: the module's store serves one at head already.
    with fresh_database(backend, tmp_path_factory.mktemp("m0006")) as url:
        upgrade(url, revision="0005")
        engine = create_engine(url)
        try:
            with engine.begin() as connection:
                study = connection.execute(text(
                    "INSERT INTO studies (name, description, assignment, block_size, min_tests, "
                    "seed, enrolled, created_at) VALUES ('m', '', 'blocked', 4, 4, 1, 0, "
                    "CURRENT_TIMESTAMP) RETURNING id")).scalar_one()
                person = connection.execute(text(
                    "INSERT INTO participants (study_id, join_code, condition, created_at) "
                    "VALUES (:s, 'CCCC-DDDD', 'baseline', CURRENT_TIMESTAMP) RETURNING id"),
                    {"s": study}).scalar_one()
                insert = text(
                    "INSERT INTO demonstrations (participant_id, track_seed, start, length, "
                    "source, npz, npz_bytes, sha256, has_thumbnail, used, created_at, "
                    "updated_at) VALUES (:p, 1, '{}', 3, 'human', :npz, 1, 'x', false, true, "
                    "CURRENT_TIMESTAMP, CURRENT_TIMESTAMP)")
                for _ in range(2):
                    connection.execute(insert, {"p": person, "npz": b"x"})
            upgrade(url)
            with engine.begin() as connection:
                keys = connection.execute(text("SELECT drive_key FROM demonstrations")).all()
                assert [tuple(k) for k in keys] == [(None,), (None,)]
                connection.execute(text("UPDATE demonstrations SET drive_key = 'k1' WHERE id = "
                                        "(SELECT MIN(id) FROM demonstrations)"))
            with pytest.raises(IntegrityError), engine.begin() as connection:
                connection.execute(text("UPDATE demonstrations SET drive_key = 'k1'"))
        finally:
            engine.dispose()
