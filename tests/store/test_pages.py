"""Keyset pages of the store's lists, on each backend: `limit` and `after` (docs/api.md, "Pages").

A page is the rows after the id `after`, by id (the audit log newest first), at most `limit`;
asking for a page of a participant or a policy that does not exist is still a 404, and a page past
the end is empty, not an error.
"""

from __future__ import annotations

import uuid

import pytest

from interpretrt.store_api.client import StoreClient
from interpretrt.store_api.errors import InvalidInput, NotFound
from tests.store import payloads


def test_pages_of_a_participants_demonstrations(client: StoreClient) -> None:
    study = client.create_study(f"pages-{uuid.uuid4().hex[:8]}")
    participant = client.create_participant(study.id, condition="interpret")
    ids = [client.add_demonstration(participant.id, payloads.demonstration(steps=20).to_npz()).id
           for _ in range(5)]
    first = client.list_demonstrations(participant.id, limit=2)
    rest = client.list_demonstrations(participant.id, after=first[-1].id)
    assert [d.id for d in first] == ids[:2] and [d.id for d in rest] == ids[2:]
    assert client.list_demonstrations(participant.id, after=ids[-1]) == []
    assert [d.id for d in client.list_demonstrations(participant.id, used=True, limit=10,
                                                     after=ids[0])] == ids[1:]
    with pytest.raises(NotFound):
        client.list_demonstrations(participant.id + 10_000, limit=2)


def test_pages_of_studies_and_participants(client: StoreClient) -> None:
    study = client.create_study(f"pages-{uuid.uuid4().hex[:8]}")
    ids = [client.create_participant(study.id).id for _ in range(4)]
    pages = [client.list_participants(study.id, limit=3),
             client.list_participants(study.id, limit=3, after=ids[2])]
    assert [[p.id for p in page] for page in pages] == [ids[:3], ids[3:]]
    assert [s.id for s in client.list_studies(after=study.id - 1, limit=1)] == [study.id]


@pytest.mark.parametrize("limit", [0, 1001])
def test_a_page_size_out_of_range_is_refused(client: StoreClient, limit: int) -> None:
    with pytest.raises(InvalidInput):
        client.list_studies(limit=limit)
