"""A demonstration's npz is cached by the browser for good when asked for by its sha256, and
revalidated (ETag, 304 without its bytes) otherwise; only its owner gets either answer.
(The test drive's trajectory: `test_jobs.py`.)"""

from __future__ import annotations

import hashlib

from interpretrt.demonstration import Demonstration
from tests.gateway.conftest import ParticipantFactory
from tests.gateway.payloads import valid_npz


def test_a_demonstration_asked_for_by_its_sha256_is_cached_for_good(
        participants: ParticipantFactory) -> None:
    client = participants("baseline")
    npz = valid_npz(60, 11)
    demo = client.post("/demonstrations", content=npz).json()
    assert demo["sha256"] == hashlib.sha256(npz).hexdigest()
    path = f"/demonstrations/{demo['id']}/npz"

    named = client.get(path, params={"v": demo["sha256"]})
    assert named.status_code == 200 and named.content == npz
    assert named.headers["cache-control"] == "private, max-age=31536000, immutable"
    assert named.headers["etag"] == f'"{demo["sha256"]}"'
    assert len(Demonstration.from_npz(named.content)) == 60

    # Without the sha256 (or with a stale one) the browser must ask again before reusing it.
    for params in ({}, {"v": "0" * 64}):
        plain = client.get(path, params=params)
        assert plain.status_code == 200 and plain.content == npz
        assert plain.headers["cache-control"] == "private, no-cache"

    again = client.get(path, headers={"If-None-Match": named.headers["etag"]})
    assert again.status_code == 304 and again.content == b""
    assert again.headers["etag"] == named.headers["etag"]
    changed = client.get(path, headers={"If-None-Match": '"another"'})
    assert changed.status_code == 200 and changed.content == npz


def test_another_participant_gets_neither_the_bytes_nor_a_304(
        participants: ParticipantFactory) -> None:
    owner, other = participants("baseline"), participants("baseline")
    demo = owner.post("/demonstrations", content=valid_npz(40, 12)).json()
    path = f"/demonstrations/{demo['id']}/npz"
    for headers in ({}, {"If-None-Match": f'"{demo["sha256"]}"'}):
        refused = other.get(path, params={"v": demo["sha256"]}, headers=headers)
        assert refused.status_code == 404, refused.text
        assert "etag" not in refused.headers and "cache-control" not in refused.headers
