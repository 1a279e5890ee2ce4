"""Lists come a page at a time: `?limit=` / `?after=`, and `Link: rel="next"` to the next page.

Through the real gateway and store (docs/api.md, "Pages"): following the links reads the whole
list exactly once, in order; a bad page parameter is a 422 naming it; the audit log pages from
the newest entry back.
"""

from __future__ import annotations

import uuid
from typing import Any

import httpx
import pytest

from tests.gateway.conftest import ParticipantFactory
from tests.gateway.payloads import valid_npz


def _pages(client: httpx.Client, path: str, **params: Any) -> list[list[dict[str, Any]]]:
    """Every page of a list, following `Link: rel="next"` until there is none."""
    pages: list[list[dict[str, Any]]] = []
    response = client.get(path, params=params)
    while True:
        assert response.status_code == 200, response.text
        pages.append(response.json())
        following = response.links.get("next")
        if following is None:
            return pages
        assert len(pages) < 50, "the next links never end"
        # The link is relative to the gateway (it starts with /api/v1/...).
        response = client.get(str(response.url.join(following["url"])))


@pytest.fixture(scope="module")
def seven_participants(experimenter: httpx.Client) -> tuple[int, list[int]]:
    study = experimenter.post("/studies", json={"name": f"pages-{uuid.uuid4().hex}"}).json()
    ids = []
    for _ in range(7):
        enrolled = experimenter.post(f"/studies/{study['id']}/participants", json={})
        assert enrolled.status_code == 201, enrolled.text
        ids.append(enrolled.json()["id"])
    return study["id"], ids


def test_following_the_links_reads_every_participant_once_in_order(
        experimenter: httpx.Client, seven_participants: tuple[int, list[int]]) -> None:
    study_id, ids = seven_participants
    pages = _pages(experimenter, f"/studies/{study_id}/participants", limit=3)
    assert [len(page) for page in pages] == [3, 3, 1]
    assert [p["id"] for page in pages for p in page] == ids
    whole = experimenter.get(f"/studies/{study_id}/participants")
    assert "next" not in whole.links and [p["id"] for p in whole.json()] == ids


def test_a_page_that_ends_the_list_exactly_has_no_next_link(
        experimenter: httpx.Client, seven_participants: tuple[int, list[int]]) -> None:
    study_id, ids = seven_participants
    last = experimenter.get(f"/studies/{study_id}/participants",
                            params={"limit": 2, "after": ids[4]})
    assert [p["id"] for p in last.json()] == ids[5:] and "next" not in last.links
    assert experimenter.get(f"/studies/{study_id}/participants",
                            params={"after": ids[-1]}).json() == []


@pytest.mark.parametrize(("params", "field"), [
    ({"limit": 0}, "limit"), ({"limit": 1001}, "limit"), ({"limit": "many"}, "limit"),
    ({"after": -1}, "after"),
])
def test_a_bad_page_parameter_is_a_422_naming_it(experimenter: httpx.Client,
                                                 params: dict[str, Any], field: str) -> None:
    response = experimenter.get("/studies", params=params)
    assert response.status_code == 422, response.text
    assert field in response.text


def test_a_participants_demonstrations_page_too(participants: ParticipantFactory) -> None:
    client = participants("baseline")
    made = []
    for seed in range(3):
        created = client.post("/demonstrations", content=valid_npz(steps=30, seed=seed),
                              headers={"Content-Type": "application/octet-stream"})
        assert created.status_code == 201, created.text
        made.append(created.json()["id"])
    pages = _pages(client, "/demonstrations", limit=2)
    assert [[d["id"] for d in page] for page in pages] == [made[:2], made[2:]]
    assert "limit=2" in client.get("/demonstrations", params={"limit": 2}).headers["link"]


def test_the_audit_log_pages_from_the_newest_back(experimenter: httpx.Client,
                                                   participants: ParticipantFactory) -> None:
    client = participants("baseline")
    deleted = []
    for seed in range(4):  # each deletion for good writes one audit entry
        created = client.post("/demonstrations", content=valid_npz(steps=30, seed=seed),
                              headers={"Content-Type": "application/octet-stream"})
        gone = experimenter.request("DELETE", f"/admin/demonstrations/{created.json()['id']}",
                                    json={"reason": "a test of the audit log's pages"})
        assert gone.status_code == 200, gone.text
        deleted.append(gone.json()["id"])
    pages = _pages(experimenter, "/admin/audit", limit=3)
    ids = [entry["id"] for page in pages for entry in page]
    assert len(pages) >= 2 and set(deleted) <= set(ids)
    assert ids == sorted(ids, reverse=True) and len(set(ids)) == len(ids)


def test_the_api_description_names_the_page_parameters(experimenter: httpx.Client) -> None:
    spec = experimenter.get("/openapi.json").json()
    for path in ("/api/v1/studies", "/api/v1/studies/{study_id}/participants",
                 "/api/v1/demonstrations", "/api/v1/rollouts", "/api/v1/admin/audit",
                 "/api/v1/admin/policies/{policy_id}/evaluations"):
        names = {p["name"] for p in spec["paths"][path]["get"]["parameters"]}
        assert {"limit", "after"} <= names, (path, names)
