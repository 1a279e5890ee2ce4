"""Input a fuzzer or a careless caller sends, through a real store process on each backend: ids
and seeds beyond what the columns hold, job ids that are not ids, control characters, hostile
npz archives and JSON that nests too deeply. Each is a 4xx that says what was wrong; none is a
500, and a 500 the store does give (its database broken under it) leaves the connection usable."""

from __future__ import annotations

import http.client
import json
import sqlite3
import uuid
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import psycopg
import pytest
from sqlalchemy.engine import make_url

from interpretrt.store_api.client import TOKEN_HEADER, StoreClient
from interpretrt.store_api.errors import InvalidInput, NotFound, Unavailable
from tests.store import payloads
from tests.store.databases import fresh_database
from tests.store.servers import StoreServer

BEYOND = [2**31, 2**63, 2**64 + 1, 0, -1]
NPZ = "application/octet-stream"


@pytest.fixture
def participant_id(client: StoreClient) -> int:
    study = client.create_study(f"bad-input-{uuid.uuid4().hex[:8]}")
    return client.create_participant(study.id, condition="interpret").id


def _http(server: StoreServer, token: str) -> httpx.Client:
    return httpx.Client(base_url=server.url, headers={TOKEN_HEADER: token}, timeout=30.0)


def _refused(response: httpx.Response, *words: str) -> str:
    assert 400 <= response.status_code < 500, (response.status_code, response.text)
    message = str(response.json()["error"]["message"])
    for word in words:
        assert word in message, message
    return message


@pytest.mark.parametrize("number", BEYOND)
def test_ids_beyond_the_columns_are_422(server: StoreServer, token: str, number: int) -> None:
    with _http(server, token) as http:
        for path in (f"/studies/{number}", f"/participants/{number}/status",
                     f"/demonstrations/{number}/npz", f"/policies/{number}/rollouts",
                     f"/rollouts/{number}", f"/evaluations/{number}"):
            response = http.get(path)
            assert response.status_code == 422, (path, response.text)
        assert http.get("/jobs", params={"participant_id": number}).status_code == 422
        assert http.get("/studies").status_code == 200  # and the store carries on


def test_body_ids_and_seeds_beyond_their_range_are_422(client: StoreClient, server: StoreServer,
                                                       token: str, participant_id: int) -> None:
    policy = client.create_policy(participant_id, {"kind": "mlp"}, payloads.weights())
    with _http(server, token) as http:
        for number in (2**31, 2**63):
            _refused(http.post(f"/participants/{participant_id}/history",
                               json={"policy_id": number}), "policy_id")
            _refused(http.post(f"/participants/{participant_id}/submission",
                               json={"policy_id": number}), "policy_id")
            _refused(http.put(f"/participants/{participant_id}/instructions/order",
                              json={"ids": [number]}), "ids")
            _refused(http.post("/jobs", json={"kind": "train", "participant_id": number}),
                     "participant_id")
            meta = json.dumps({"purpose": "test", "track_seed": number})
            _refused(http.post(f"/policies/{policy.id}/rollouts", data={"meta": meta}),
                     "track_seed")
        _refused(http.post("/jobs/x1234567/progress", json={"fraction": 0.5, "attempt": 2**63}),
                 "attempt")
        _refused(http.get("/jobs/reconcile", params={"queued_older_than_s": 1e300}))
    assert client.list_rollouts(policy.id) == []


@pytest.mark.parametrize("track_seed", [2**31, 2**63, -1])
def test_a_demonstration_on_a_seed_beyond_the_range_is_422(
        client: StoreClient, participant_id: int, track_seed: int) -> None:
    npz = payloads.archive(metadata_text=payloads.metadata_with(track_seed=track_seed))
    with pytest.raises(InvalidInput, match=r"track_seed must be an integer in \[0, 2147483647\]"):
        client.add_demonstration(participant_id, npz)
    assert client.list_demonstrations(participant_id) == []


@pytest.mark.parametrize(("make", "words"), [
    (payloads.huge_shape_npz, ("declares shape (1099511627776, 8, 7)", "holds")),
    (payloads.huge_string_npz, ("'metadata' declares shape",)),
    (payloads.deep_metadata_npz, ("nests too deeply",)),
    (lambda: payloads.archive(metadata_text=payloads.metadata_with(source="hu\0man")),
     ("source", "NUL")),
    (lambda: payloads.archive(metadata_text=payloads.metadata_with(metrics={"a": "\ud800"})),
     ("surrogate",)),
])
def test_hostile_npz_archives_are_refused_unread(client: StoreClient, participant_id: int,
                                                 make: object, words: tuple[str, ...]) -> None:
    with pytest.raises(InvalidInput) as refused:
        client.add_demonstration(participant_id, make())  # type: ignore[operator]
    assert refused.value.status == 422
    for word in words:
        assert word in refused.value.message
    assert client.list_demonstrations(participant_id) == []


def test_job_ids_that_are_not_ids(client: StoreClient, server: StoreServer, token: str) -> None:
    for job_id in ("?", "a/b", "#x", "..", "x" * 65, "nul\0"):
        with pytest.raises((NotFound, InvalidInput)):
            client.get_job(job_id)  # the client percent-encodes: one path segment, never a query
    with _http(server, token) as http:
        _refused(http.get("/jobs/nul%00id"), "job_id")
        _refused(http.post("/jobs/nul%00id/claim", json={"worker": "w"}), "job_id")
        _refused(http.get("/jobs", params={"parent_id": "a\0b"}), "parent_id")
        _refused(http.get("/audit", params={"target_type": "x\0"}), "target_type")
        assert http.get("/jobs").status_code == 200


def _send(http: httpx.Client, path: str, body: object) -> httpx.Response:
    """POST `body` as JSON with every non-ASCII character escaped (`\\ud800` included, which
    httpx's own encoder cannot write)."""
    return http.post(path, content=json.dumps(body),
                     headers={"Content-Type": "application/json"})


@pytest.mark.parametrize("bad", ["\0", "\x07", "\x1b[31m", "\ud800"])
def test_control_characters_are_refused_in_free_text(client: StoreClient, server: StoreServer,
                                                     token: str, participant_id: int,
                                                     bad: str) -> None:
    study = client.create_study(f"ctl-{uuid.uuid4().hex[:8]}")
    job = client.create_job("train", participant_id=participant_id)
    client.claim_job(job.id, "worker-1")
    with _http(server, token) as http:
        for path, body, field in (
                ("/studies", {"name": f"study {bad}"}, "name"),
                ("/studies", {"name": "fine", "description": f"x{bad}"}, "description"),
                (f"/studies/{study.id}/participants", {"label": f"P{bad}"}, "label"),
                (f"/participants/{participant_id}/instructions", {"text": f"slow {bad} down"},
                 "text"),
                ("/participants/join", {"join_code": f"AB{bad}CD"}, "join_code"),
                ("/jobs", {"kind": "train", "parent_id": f"p{bad}"}, "parent_id")):
            _refused(_send(http, path, body), field)
        if bad == "\ud800":  # JSON columns take control characters, but never a surrogate
            _refused(_send(http, f"/jobs/{job.id}/complete", {"result": {"note": bad}}),
                     "result", "surrogate")
        # A worker's own diagnostics are stored whatever an exception held, made storable: the
        # one control character (or surrogate) leading each `bad` becomes U+FFFD.
        shown = "\ufffd" + bad[1:]
        progress = _send(http, f"/jobs/{job.id}/progress", {"fraction": 0.1,
                                                           "message": f"batch {bad} 3"})
        assert progress.status_code == 200, progress.text
        assert progress.json()["message"] == f"batch {shown} 3"
        failed = _send(http, f"/jobs/{job.id}/fail", {"error": f"it {bad} broke"})
        assert failed.status_code == 200, failed.text
        assert failed.json()["error"] == f"it {shown} broke"
    assert client.list_instructions(participant_id) == []
    assert client.list_participants(study.id) == []


def test_json_nested_too_deeply_is_refused(client: StoreClient, server: StoreServer,
                                           token: str, participant_id: int) -> None:
    job = client.create_job("train", participant_id=participant_id)
    client.claim_job(job.id, "worker-1")
    with _http(server, token) as http:
        _refused(_send(http, f"/jobs/{job.id}/complete", {"result": {"deep": _nested(40)}}),
                 "result", "32 levels")
        _refused(_send(http, "/jobs", {"kind": "train", "payload": {"deep": _nested(40)}}),
                 "payload")
        deep = '{"kind": "train", "payload": ' + "[" * 50_000 + "]" * 50_000 + "}"
        response = http.post("/jobs", content=deep, headers={"Content-Type": "application/json"})
        assert response.status_code == 400, response.text  # a body FastAPI cannot parse
    assert client.get_job(job.id).state == "running"


def test_multiline_text_keeps_tabs_and_newlines(client: StoreClient, participant_id: int) -> None:
    study = client.create_study(f"ok-{uuid.uuid4().hex[:8]}",
                                description="line one\n\tline two\r\n")
    assert study.description == "line one\n\tline two\r\n"
    instruction = client.add_instruction(participant_id, "slow down\tbefore\nturns")
    assert instruction.text == "slow down before turns"


def _nested(depth: int) -> object:
    value: object = 1
    for _ in range(depth):
        value = [value]
    return value


def _break_audit_table(database_url: str) -> None:
    """Drop the audit table under the running store: its next read of it fails for real."""
    url = make_url(database_url)
    if url.get_backend_name() == "sqlite":
        with sqlite3.connect(str(url.database)) as connection:
            connection.execute("DROP TABLE audit_log")
        return
    plain = url.set(drivername="postgresql").render_as_string(hide_password=False)
    with psycopg.connect(plain, autocommit=True) as connection:
        connection.execute("DROP TABLE audit_log")


def test_a_store_500_leaves_the_connection_usable(backend: str, tmp_path: Path) -> None:
    token = "poison-test-token-0123"
    with fresh_database(backend, tmp_path) as database_url:
        server = StoreServer(database_url, token, tmp_path / "store.log")
        try:
            _break_audit_table(database_url)
            where = urlsplit(server.url)
            # One keep-alive connection, as the gateway's pool keeps: a server that closed it
            # after the 500 would make the second request fail, not answer.
            connection = http.client.HTTPConnection(where.hostname, where.port, timeout=30)
            headers = {TOKEN_HEADER: token}
            for path, status in (("/audit", 500), ("/studies", 200), ("/audit", 500),
                                 ("/studies", 200)):
                connection.request("GET", path, headers=headers)
                response = connection.getresponse()
                body = json.loads(response.read())
                assert response.status == status, body
                if status == 500:
                    assert body["error"]["code"] == "internal_error"
                    assert "audit_log" not in body["error"]["message"]  # internals stay in the log
                    assert response.getheader("connection") != "close"
            connection.close()
            with StoreClient(server.url, token) as store, pytest.raises(Unavailable) as failed:
                store.audit_log()
            assert failed.value.status == 500 and failed.value.code == "internal_error"
        finally:
            server.stop()
