"""The store's read paths through a real store process on each backend: the one-read status of
a participant (what the gateway's `/me` shows), listings that check the participant in the same
query, and the async client's lean transport carrying every kind of request."""

from __future__ import annotations

import asyncio
import uuid
from pathlib import Path

import pytest

from interpretrt.demonstration import Demonstration
from interpretrt.store_api.client import AsyncStoreClient, StoreClient
from interpretrt.store_api.errors import NotFound
from tests.store import payloads
from tests.store.servers import StoreServer


def _policy_meta() -> dict[str, object]:
    return {"kind": "mlp", "instructions": [], "demonstration_ids": []}


def test_status_is_the_participant_with_its_policy_and_the_study_minimum(
        client: StoreClient) -> None:
    study = client.create_study(f"status-{uuid.uuid4().hex[:8]}", min_tests=3)
    person = client.create_participant(study.id, label="p1", condition="baseline")
    status = client.participant_status(person.id)
    assert status.current_policy_id is None and status.min_tests == 3
    assert status.model_dump(exclude={"current_policy_id", "min_tests"}) == \
        client.get_participant(person.id).model_dump()
    first = client.create_policy(person.id, _policy_meta(), payloads.weights())
    second = client.create_policy(person.id, _policy_meta(), payloads.weights(value=0.1))
    client.create_rollout(second.id, {"purpose": "test", "track_seed": 0, "start": {},
                                      "metrics": {"eas": 10.0}, "eas": 10.0})
    status = client.participant_status(person.id)
    assert status.current_policy_id == second.id > first.id
    assert status.current_policy_id == client.get_agent(person.id).current_policy_id
    assert status.tested_count == 1 == client.get_participant(person.id).tested_count


def test_a_participant_of_another_study_has_its_own_minimum(client: StoreClient) -> None:
    strict = client.create_study(f"strict-{uuid.uuid4().hex[:8]}", min_tests=9)
    lax = client.create_study(f"lax-{uuid.uuid4().hex[:8]}", min_tests=0)
    one = client.create_participant(strict.id, condition="interpret")
    other = client.create_participant(lax.id, condition="interpret")
    assert (client.participant_status(one.id).min_tests,
            client.participant_status(other.id).min_tests) == (9, 0)


def test_reads_of_an_unknown_participant_are_404(client: StoreClient) -> None:
    missing = 10**9
    reads = (client.participant_status, client.get_participant, client.list_instructions,
             client.list_demonstrations, client.history, client.list_policies)
    for read in reads:
        with pytest.raises(NotFound) as caught:
            read(missing)
        assert caught.value.code == "participant_not_found", read


def test_listings_of_a_new_participant_are_empty_and_filter_by_used(
        client: StoreClient) -> None:
    study = client.create_study(f"lists-{uuid.uuid4().hex[:8]}")
    person = client.create_participant(study.id, condition="interpret")
    assert (client.list_instructions(person.id), client.list_demonstrations(person.id),
            client.history(person.id), client.list_policies(person.id)) == ([], [], [], [])
    kept = client.add_instruction(person.id, "stay in the middle")
    client.add_instruction(person.id, "brake early", used=False)
    assert [i.id for i in client.list_instructions(person.id, used=True)] == [kept.id]
    demo = client.add_demonstration(person.id, payloads.demonstration().to_npz(), used=False)
    assert client.list_demonstrations(person.id, used=True) == []
    assert [d.id for d in client.list_demonstrations(person.id, used=False)] == [demo.id]


def test_the_async_client_carries_json_multipart_bytes_and_errors(server: StoreServer,
                                                                  token: str) -> None:
    demonstration = payloads.demonstration(steps=300)

    async def scenario() -> tuple[object, ...]:
        async with AsyncStoreClient(server.url, token, max_connections=2) as store:
            study = await store.create_study(f"async-{uuid.uuid4().hex[:8]}", min_tests=2)
            person = await store.create_participant(study.id, condition="interpret")
            # More requests at once than connections: they wait for one, none fails.
            added = await asyncio.gather(*(store.add_instruction(person.id, f"rule {i}")
                                           for i in range(6)))
            demo = await store.add_demonstration(person.id, demonstration.to_npz())
            npz = await store.demonstration_npz(demo.id)
            status = await store.participant_status(person.id)
            try:
                await store.get_participant(10**9)
            except NotFound as exc:
                missing = exc.code
            listed = await store.list_instructions(person.id)
            return len(added), npz, status.min_tests, missing, len(listed)

    count, npz, min_tests, missing, listed = asyncio.run(scenario())
    assert (count, min_tests, missing, listed) == (6, 2, "participant_not_found", 6)
    assert Demonstration.from_npz(npz).actions.tolist() == \
        Demonstration.from_npz(demonstration.to_npz()).actions.tolist()


def _worker_processes(pid: int) -> list[int]:
    """uvicorn's worker processes under `pid` (not multiprocessing's resource tracker)."""
    with open(f"/proc/{pid}/task/{pid}/children") as listing:
        children = [int(child) for child in listing.read().split()]
    return [child for child in children
            if b"multiprocessing.spawn" in Path(f"/proc/{child}/cmdline").read_bytes()]


def test_several_worker_processes_share_one_database(database_url: str, token: str,
                                                     tmp_path: Path) -> None:
    store = StoreServer(database_url, token, tmp_path / "store.log",
                        extra_env={"INTERPRET_STORE_WORKERS": "2"})
    try:
        workers = _worker_processes(store.process.pid)
        with StoreClient(store.url, token) as client:
            study = client.create_study(f"workers-{uuid.uuid4().hex[:8]}")
            people = [client.create_participant(study.id, condition="interpret")
                      for _ in range(6)]
            statuses = [client.participant_status(person.id) for person in people]
        assert len(workers) == 2
        assert [status.id for status in statuses] == [person.id for person in people]
    finally:
        store.stop()
    assert not any(Path(f"/proc/{pid}").exists() for pid in workers)
