"""Auth and ownership: 401 without a valid credential, 403 for the wrong role, 404 for another
participant's records, on every owned route."""

from __future__ import annotations

import httpx
import pytest

from tests.gateway.conftest import EXPERIMENTER_KEY, ParticipantFactory, System
from tests.gateway.payloads import valid_npz

PARTICIPANT_ROUTES = [("GET", "/me"), ("GET", "/instructions"), ("GET", "/demonstrations"),
                      ("GET", "/history"), ("GET", "/strategy"), ("POST", "/train-and-test")]


def _error(response: httpx.Response) -> dict[str, object]:
    body = response.json()
    assert set(body) == {"error"} and {"code", "message", "details"} <= set(body["error"])
    return body["error"]  # type: ignore[no-any-return]


@pytest.mark.parametrize(("method", "path"), PARTICIPANT_ROUTES + [("GET", "/studies")])
@pytest.mark.parametrize("header", [None, "Bearer not-a-real-token", "Basic abc"])
def test_missing_or_bad_credentials_are_401(system: System, method: str, path: str,
                                            header: str | None) -> None:
    headers = {"Authorization": header} if header else {}
    response = httpx.request(method, system.gateway_url + "/api/v1" + path, headers=headers)
    assert response.status_code == 401, response.text
    assert _error(response)["code"] == "unauthorized"
    assert response.headers["www-authenticate"] == 'Bearer realm="interpret"'


def test_openapi_declares_who_may_call_each_route(system: System) -> None:
    spec = httpx.get(system.gateway_url + "/api/v1/openapi.json").json()
    schemes = spec["components"]["securitySchemes"]
    assert schemes["bearer"] == {"type": "http", "scheme": "bearer",
                                 "description": schemes["bearer"]["description"]}
    assert schemes["experimenterKey"]["in"] == "header"
    assert schemes["experimenterKey"]["name"] == "X-API-Key"
    paths = spec["paths"]
    for _, path in PARTICIPANT_ROUTES:
        for operation in paths["/api/v1" + path].values():
            assert operation["security"] == [{"bearer": []}], path
    # The experimenter sends either header: the two are alternatives.
    assert paths["/api/v1/studies"]["get"]["security"] == [{"bearer": []},
                                                           {"experimenterKey": []}]
    assert "security" not in paths["/api/v1/join"]["post"]


def test_participant_cannot_reach_experimenter_routes(participants: ParticipantFactory,
                                                      study_id: int) -> None:
    client = participants()
    for method, path in [("GET", "/studies"), ("POST", "/studies"),
                         ("GET", f"/studies/{study_id}/participants"),
                         ("GET", "/admin/audit"),
                         ("DELETE", "/admin/instructions/1")]:
        response = client.request(method, path, json={"name": "x", "reason": "x"})
        assert response.status_code == 403, (method, path, response.text)
        assert _error(response)["code"] == "forbidden"


def test_experimenter_key_is_the_wrong_role_on_participant_routes(system: System) -> None:
    headers = {"Authorization": f"Bearer {EXPERIMENTER_KEY}"}
    for method, path in PARTICIPANT_ROUTES:
        response = httpx.request(method, system.gateway_url + "/api/v1" + path, headers=headers)
        assert response.status_code == 403, (path, response.text)


def test_join_with_unknown_code_is_refused(system: System) -> None:
    response = httpx.post(system.gateway_url + "/api/v1/join", json={"join_code": "NOPE0000"})
    assert response.status_code == 404
    assert "join code" in _error(response)["message"]  # type: ignore[operator]


def test_rejoining_replaces_the_token(system: System, experimenter: httpx.Client,
                                      study_id: int) -> None:
    code = experimenter.post(f"/studies/{study_id}/participants", json={}).json()["join_code"]
    me = system.gateway_url + "/api/v1/me"
    first = httpx.post(system.gateway_url + "/api/v1/join", json={"join_code": code}).json()
    # Used once, so the gateway has it in its token cache when the participant joins again.
    assert httpx.get(me, headers={"Authorization": f"Bearer {first['token']}"}).status_code == 200
    second = httpx.post(system.gateway_url + "/api/v1/join", json={"join_code": code}).json()
    old = httpx.get(me, headers={"Authorization": f"Bearer {first['token']}"})
    new = httpx.get(me, headers={"Authorization": f"Bearer {second['token']}"})
    assert (old.status_code, new.status_code) == (401, 200)


def test_one_participant_cannot_read_or_change_anothers_records(
        participants: ParticipantFactory) -> None:
    owner, intruder = participants("interpret"), participants("interpret")
    instruction = owner.post("/instructions", json={"text": "stay in the middle"}).json()
    demo = owner.post("/demonstrations", content=valid_npz()).json()
    attempts = [
        ("PATCH", f"/instructions/{instruction['id']}", {"json": {"used": False}}),
        ("DELETE", f"/instructions/{instruction['id']}", {}),
        ("GET", f"/demonstrations/{demo['id']}", {}),
        ("GET", f"/demonstrations/{demo['id']}/npz", {}),
        ("PATCH", f"/demonstrations/{demo['id']}", {"json": {"used": False}}),
        ("DELETE", f"/demonstrations/{demo['id']}", {}),
    ]
    for method, path, kwargs in attempts:
        response = intruder.request(method, path, **kwargs)
        assert response.status_code == 404, (method, path, response.text)
        assert _error(response)["code"] == "not_found"
    # Nothing changed, and the intruder's own lists hold nothing of the owner's.
    assert owner.get(f"/demonstrations/{demo['id']}").json()["used"] is True
    assert [i["used"] for i in owner.get("/instructions").json()] == [True]
    assert intruder.get("/instructions").json() == []
    assert intruder.get("/demonstrations").json() == []


def test_unknown_job_and_policy_ids_are_404(participants: ParticipantFactory) -> None:
    # Another participant's ids get this same answer (see test_jobs and test_policy).
    intruder = participants("interpret")
    for path in ("/jobs/0123456789abcdef0123456789abcdef", "/policies/999999",
                 "/jobs/0123456789abcdef0123456789abcdef/events"):
        response = intruder.get(path)
        assert response.status_code == 404, (path, response.text)
