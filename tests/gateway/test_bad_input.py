"""Input a fuzzer or a careless client sends, through the real gateway and store on each backend:
hostile npz uploads, ids beyond what the store's columns hold, job ids that are not ids, control
characters in free text, overlong tokens, and CSV cells that a spreadsheet would run. Each is a
4xx that says what was wrong; none reaches the store as a crash."""

from __future__ import annotations

import csv
import http.client
import io
import json
import uuid
from collections.abc import Iterator
from urllib.parse import urlsplit

import httpx
import pytest

from tests.gateway.conftest import EXPERIMENTER_KEY, ParticipantFactory, System
from tests.store import payloads as hostile
from tests.store.databases import fresh_database, postgres_reachable
from tests.support.factories import demonstration

OCTET = {"Content-Type": "application/octet-stream"}
BEYOND = [2**31, 2**63, 2**64 + 7, 0, -1]


@pytest.fixture(scope="module", params=["sqlite", pytest.param("postgres",
                                                                marks=pytest.mark.postgres)])
def stack(request: pytest.FixtureRequest,
          tmp_path_factory: pytest.TempPathFactory) -> Iterator[System]:
    """A store and gateway of this module's own, on SQLite or on PostgreSQL."""
    if request.param == "postgres" and (why := postgres_reachable()):
        pytest.skip(why)
    tmp = tmp_path_factory.mktemp(f"bad-input-{request.param}")
    with fresh_database(request.param, tmp) as url:
        system = System(tmp, database_url=url)
        with system.store(), system.gateway():
            yield system


@pytest.fixture(scope="module")
def admin(stack: System) -> Iterator[httpx.Client]:
    with httpx.Client(base_url=stack.gateway_url + "/api/v1", timeout=30.0,
                      headers={"Authorization": f"Bearer {EXPERIMENTER_KEY}"}) as client:
        yield client


@pytest.fixture(scope="module")
def people(stack: System, admin: httpx.Client) -> Iterator[ParticipantFactory]:
    study = admin.post("/studies", json={"name": f"bad-input-{uuid.uuid4().hex[:8]}"})
    assert study.status_code == 201, study.text
    factory = ParticipantFactory(stack, admin, study.json()["id"])
    yield factory
    factory.close()


def _refused(response: httpx.Response, status: int | tuple[int, ...], *words: str) -> str:
    allowed = status if isinstance(status, tuple) else (status,)
    assert response.status_code in allowed, (response.request.url, response.text)
    message = str(response.json()["error"]["message"])
    for word in words:
        assert word in message, message
    return message


def _raw_json(client: httpx.Client, method: str, path: str, body: object) -> httpx.Response:
    """`body` as JSON with non-ASCII escaped, so a lone surrogate travels as `\\ud800`."""
    return client.request(method, path, content=json.dumps(body),
                          headers={"Content-Type": "application/json"})


@pytest.mark.parametrize(("make", "words"), [
    (hostile.huge_shape_npz, ("declares shape (1099511627776, 8, 7)",)),
    (hostile.huge_string_npz, ("'metadata' declares shape",)),
    (hostile.deep_metadata_npz, ("nests too deeply",)),
    (lambda: hostile.archive(metadata_text=hostile.metadata_with(track_seed=2**63)),
     ("track_seed must be an integer in [0, 2147483647]",)),
    (lambda: hostile.archive(metadata_text=hostile.metadata_with(track_seed=-5)),
     ("track_seed",)),
    (lambda: hostile.archive(metadata_text=hostile.metadata_with(source="hu\0man")),
     ("source", "NUL")),
    (lambda: hostile.archive(metadata_text=hostile.metadata_with(
        start={"tile": 10**30})), ("tile",)),
])
def test_hostile_npz_uploads_are_422_and_store_nothing(people: ParticipantFactory, make: object,
                                                       words: tuple[str, ...]) -> None:
    client = people("interpret")
    response = client.post("/demonstrations", content=make(), headers=OCTET)  # type: ignore[operator]
    _refused(response, 422, *words)
    assert response.json()["error"]["code"] == "invalid_demonstration"
    assert client.get("/demonstrations").json() == []


@pytest.mark.parametrize("number", BEYOND)
def test_ids_beyond_their_range_are_422_not_a_store_crash(people: ParticipantFactory,
                                                          admin: httpx.Client,
                                                          number: int) -> None:
    client = people("interpret")
    for method, path, body in (
            ("GET", f"/demonstrations/{number}", None),
            ("GET", f"/demonstrations/{number}/npz", None),
            ("PATCH", f"/demonstrations/{number}", {"used": False}),
            ("PATCH", f"/instructions/{number}", {"used": False}),
            ("DELETE", f"/instructions/{number}", None),
            ("GET", f"/policies/{number}", None),
            ("GET", f"/rollouts/{number}/trajectory", None),
            ("GET", f"/rollouts?policy_id={number}", None),
            ("POST", "/submit", {"policy_id": number}),
            ("POST", "/rollouts", {"policy_id": number})):
        _refused(client.request(method, path, json=body), 422)
    for method, path, body in (
            ("GET", f"/studies/{number}", None),
            ("GET", f"/studies/{number}/participants", None),
            ("POST", f"/studies/{number}/participants", {}),
            ("GET", f"/participants/{number}", None),
            ("POST", f"/admin/participants/{number}/evaluations", {}),
            ("POST", "/admin/participants/1/evaluations", {"policy_id": number}),
            ("GET", f"/admin/policies/{number}/evaluations", None),
            ("DELETE", f"/admin/demonstrations/{number}", {"reason": "test"}),
            ("GET", f"/admin/studies/{number}/overview", None),
            ("GET", f"/admin/studies/{number}/export/participants.csv", None)):
        _refused(admin.request(method, path, json=body), 422)
    assert client.get("/me").status_code == 200  # the connection and the store carry on


def test_start_values_beyond_their_range_are_422(people: ParticipantFactory) -> None:
    client = people("interpret")
    for start in ({"tile": 10**6}, {"tile": 2**63}, {"tile": -1}, {"speed": 10**400},
                  {"lateral_offset": 2.0}, {"fraction": 1.0}):
        _refused(_raw_json(client, "POST", "/rollouts", {"start": start}), 422, "start")


def test_job_ids_are_one_path_segment(people: ParticipantFactory, admin: httpx.Client) -> None:
    client = people("interpret")
    for raw in ("%3F", "%3Fx%3D1", "%23", "%00", "x" * 65, "%E2%98%83", "%20"):
        _refused(client.get(f"/jobs/{raw}"), 404, "no job")
        _refused(client.get(f"/jobs/{raw}/events"), 404, "no job")
        _refused(admin.get(f"/admin/jobs/{raw}"), 404, "no job")
    _refused(client.get("/jobs/a%2Fb"), 404)  # two segments: no such route
    assert client.get("/me").status_code == 200


@pytest.mark.parametrize("bad", ["\0", "\x07", "\x1b[2J", "\ud800"])
def test_control_characters_are_422_in_free_text(stack: System, people: ParticipantFactory,
                                                 admin: httpx.Client, bad: str) -> None:
    client = people("interpret")
    _refused(_raw_json(client, "POST", "/instructions", {"text": f"slow {bad} down"}), 422,
             "instruction")
    _refused(_raw_json(admin, "POST", "/studies", {"name": f"pilot {bad}"}), 422, "name")
    _refused(_raw_json(admin, "POST", "/studies", {"name": "fine", "description": bad}), 422,
             "description")
    _refused(_raw_json(admin, "POST", f"/studies/{people.study_id}/participants",
                       {"label": f"P{bad}"}), 422, "label")
    _refused(_raw_json(admin, "DELETE", "/admin/instructions/1", {"reason": f"x{bad}"}), 422,
             "reason")
    _refused(_raw_json(httpx.Client(base_url=stack.gateway_url + "/api/v1"), "POST", "/join",
                       {"join_code": f"AB{bad}CD"}), 422, "join_code")
    assert client.get("/instructions").json() == []


def test_tabs_and_newlines_in_an_instruction_fold_into_spaces(people: ParticipantFactory) -> None:
    client = people("interpret")
    response = client.post("/instructions", json={"text": "slow down\tbefore\r\nturns"})
    assert response.status_code == 201, response.text
    assert response.json()["text"] == "slow down before turns"


def test_an_overlong_or_garbled_token_is_401(stack: System) -> None:
    api = stack.gateway_url + "/api/v1"
    for token in ("x" * 257, "y" * 5000):
        response = httpx.get(api + "/me", headers={"Authorization": f"Bearer {token}"})
        _refused(response, 401, "not valid")
        response = httpx.get(api + "/studies", headers={"X-API-Key": token})
        _refused(response, 401)


def _csv(admin: httpx.Client, study_id: int, table: str) -> list[dict[str, str]]:
    response = admin.get(f"/admin/studies/{study_id}/export/{table}.csv")
    assert response.status_code == 200, response.text
    return list(csv.DictReader(io.StringIO(response.text)))


def test_csv_exports_neutralise_formulas_and_keep_numbers(stack: System,
                                                          admin: httpx.Client) -> None:
    study = admin.post("/studies", json={"name": f"=csv-{uuid.uuid4().hex[:8]}"}).json()
    factory = ParticipantFactory(stack, admin, study["id"])
    labels = ['=HYPERLINK("http://x","y")', "-5", "+1", "@SUM(A1)", "-x", "plain"]
    for label in labels:
        enrolled = admin.post(f"/studies/{study['id']}/participants",
                              json={"label": label, "condition": "interpret"})
        assert enrolled.status_code == 201, enrolled.text
    client = factory("interpret")
    for text in ("=1+1", "-2.5", "+cmd|' /C calc'!A0", "@x", "slow down"):
        assert client.post("/instructions", json={"text": text}).status_code == 201
    demo = demonstration(10, source="=2+3")
    assert client.post("/demonstrations", content=demo.to_npz(),
                       headers=OCTET).status_code == 201
    rows = _csv(admin, study["id"], "participants")
    assert [row["label"] for row in rows][:len(labels)] == [
        '\'=HYPERLINK("http://x","y")', "-5", "+1", "'@SUM(A1)", "'-x", "plain"]
    assert rows[0]["study_name"] == "'" + study["name"]
    assert [row["text"] for row in _csv(admin, study["id"], "instructions")] == [
        "'=1+1", "-2.5", "'+cmd|' /C calc'!A0", "'@x", "slow down"]
    demos = _csv(admin, study["id"], "demonstrations")
    assert demos[0]["source"] == "'=2+3" and demos[0]["length"] == "10"
    factory.close()


def test_a_store_failure_is_a_502_and_the_next_request_works(
        tmp_path_factory: pytest.TempPathFactory) -> None:
    """The store answering 5xx (its database broken under it) is the store's failure, said as
    such; the connections on both sides stay usable; a store that is gone is a 503."""
    import sqlite3

    tmp = tmp_path_factory.mktemp("store-failure")
    system = System(tmp)
    with system.store() as store, system.gateway():
        with sqlite3.connect(tmp / "store.db") as database:
            database.execute("DROP TABLE audit_log")
        where = urlsplit(system.gateway_url)
        connection = http.client.HTTPConnection(where.hostname, where.port, timeout=30)
        headers = {"Authorization": f"Bearer {EXPERIMENTER_KEY}"}
        for path, status in (("/api/v1/admin/audit", 502), ("/api/v1/studies", 200),
                             ("/api/v1/admin/audit", 502), ("/api/v1/studies", 200)):
            connection.request("GET", path, headers=headers)
            response = connection.getresponse()
            body = json.loads(response.read())
            assert response.status == status, body
            if status == 502:
                assert body["error"]["code"] == "store_error"
                assert "session store failed on this request" in body["error"]["message"]
                assert "audit_log" not in body["error"]["message"]
        store.stop()
        connection.request("GET", "/api/v1/studies", headers=headers)
        response = connection.getresponse()
        body = json.loads(response.read())
        assert response.status == 503, body
        assert "does not answer" in body["error"]["message"]
        connection.close()
