"""Demonstration uploads: accepted and listed, moved, and every bad upload refused with nothing
stored — mis-shaped, NaN, not an npz, oversized with a Content-Length and oversized chunked."""

from __future__ import annotations

from collections.abc import Iterator

import httpx
import numpy as np

from interpretrt.demonstration import Demonstration
from tests.gateway.conftest import MAX_BODY_BYTES, ParticipantFactory
from tests.gateway.payloads import incompressible, misshaped_npz, nan_npz, valid_npz


def test_upload_list_download_and_move(participants: ParticipantFactory) -> None:
    client = participants("baseline")
    data = valid_npz(steps=60, seed=3)
    created = client.post("/demonstrations", content=data,
                          headers={"Content-Type": "application/octet-stream"})
    assert created.status_code == 201, created.text
    record = created.json()
    assert record["length"] == 60 and record["used"] is True
    assert [d["id"] for d in client.get("/demonstrations").json()] == [record["id"]]
    downloaded = client.get(f"/demonstrations/{record['id']}/npz")
    back = Demonstration.from_npz(downloaded.content)
    assert np.array_equal(back.actions, Demonstration.from_npz(data).actions)

    assert client.patch(f"/demonstrations/{record['id']}", json={"used": False}).json()["used"] \
        is False
    assert client.get("/demonstrations", params={"used": "true"}).json() == []
    assert client.patch(f"/demonstrations/{record['id']}", json={"position": 1}).status_code \
        == 422
    assert client.delete(f"/demonstrations/{record['id']}").json()["used"] is False


def _refused(client: httpx.Client, status: int, needle: str, **kwargs: object) -> None:
    response = client.post("/demonstrations", **kwargs)  # type: ignore[arg-type]
    assert response.status_code == status, response.text
    assert needle in response.json()["error"]["message"], response.text


def test_bad_uploads_store_nothing(participants: ParticipantFactory) -> None:
    client = participants("interpret")
    _refused(client, 422, "(20, 8, 6)", content=misshaped_npz())
    _refused(client, 422, "finite", content=nan_npz())
    _refused(client, 422, "npz", content=b"this is not an archive")
    _refused(client, 422, "empty", content=b"")
    assert client.get("/demonstrations").json() == []


def test_oversized_upload_with_content_length(participants: ParticipantFactory) -> None:
    client = participants("interpret")
    _refused(client, 413, "limit", content=incompressible(MAX_BODY_BYTES + 1))
    assert client.get("/demonstrations").json() == []


def test_oversized_chunked_upload_is_counted(participants: ParticipantFactory) -> None:
    client = participants("interpret")
    chunk = incompressible(64 * 1024)

    def body() -> Iterator[bytes]:
        for _ in range(MAX_BODY_BYTES // len(chunk) + 2):
            yield chunk

    # A generator body has no Content-Length: httpx sends it chunked, so only counting the
    # streamed bytes can stop it.
    request = client.build_request("POST", "/demonstrations", content=body())
    assert "content-length" not in request.headers
    assert request.headers["transfer-encoding"] == "chunked"
    response = client.send(request)
    assert response.status_code == 413, response.text
    assert response.json()["error"]["code"] == "payload_too_large"
    assert client.get("/demonstrations").json() == []


def test_chunked_upload_under_the_limit_is_accepted(participants: ParticipantFactory) -> None:
    client = participants("interpret")
    data = valid_npz(steps=30)

    def body() -> Iterator[bytes]:
        for start in range(0, len(data), 4096):
            yield data[start:start + 4096]

    response = client.post("/demonstrations", content=body())
    assert response.status_code == 201, response.text
    assert response.json()["length"] == 30
