"""One error shape for every failure, and the OpenAPI document with its examples."""

from __future__ import annotations

import httpx
from fastapi.testclient import TestClient

from interpretrt.gateway.app import create_app
from interpretrt.gateway.settings import GatewaySettings
from tests.gateway.conftest import MAX_BODY_BYTES, ParticipantFactory, System


def _assert_shape(response: httpx.Response, status: int, code: str) -> dict[str, object]:
    assert response.status_code == status, response.text
    body = response.json()
    assert list(body) == ["error"]
    assert set(body["error"]) == {"code", "message", "details"}
    assert body["error"]["code"] == code
    assert isinstance(body["error"]["message"], str) and body["error"]["message"]
    return body["error"]  # type: ignore[no-any-return]


def test_unknown_route_wrong_method_and_bad_bodies(system: System,
                                                   participants: ParticipantFactory) -> None:
    client = participants("interpret")
    _assert_shape(client.get("/no-such-thing"), 404, "not_found")
    _assert_shape(client.put("/me"), 405, "method_not_allowed")
    _assert_shape(client.post("/instructions", content=b"{not json",
                              headers={"Content-Type": "application/json"}),
                  422, "invalid_request")
    error = _assert_shape(client.post("/instructions", json={"text": "ok", "extra": 1}),
                          422, "invalid_request")
    assert "extra" in error["message"]  # type: ignore[operator]
    _assert_shape(client.get("/instructions/abc"), 405, "method_not_allowed")
    _assert_shape(client.patch("/instructions/abc", json={"used": True}), 422,
                  "invalid_request")


def test_unhandled_errors_keep_the_shape() -> None:
    # The real application object, with one extra route that crashes, served in-process.
    app = create_app(GatewaySettings())

    @app.get("/api/v1/crash")
    async def crash() -> None:
        raise RuntimeError("boom")

    with TestClient(app, raise_server_exceptions=False) as client:
        response = client.get("/api/v1/crash")
    body = response.json()
    assert response.status_code == 500
    assert body["error"]["code"] == "internal_error"
    assert "boom" not in body["error"]["message"]  # internals stay in the log


def test_openapi_is_served_with_examples(system: System) -> None:
    spec = httpx.get(system.gateway_url + "/api/v1/openapi.json").json()
    paths = spec["paths"]
    for path in ("/api/v1/join", "/api/v1/instructions", "/api/v1/demonstrations",
                 "/api/v1/train-and-test", "/api/v1/jobs/{job_id}/events", "/api/v1/rollouts",
                 "/api/v1/submit", "/api/v1/strategy", "/api/v1/history"):
        assert path in paths, path
    schemas = spec["components"]["schemas"]
    assert schemas["InstructionCreate"]["examples"][0] == {"text": "slow down before sharp turns"}
    assert schemas["InstructionCreate"]["additionalProperties"] is False
    assert "ErrorResponse" in schemas
    upload = paths["/api/v1/demonstrations"]["post"]["requestBody"]["content"]
    assert "application/octet-stream" in upload
    assert httpx.get(system.gateway_url + "/api/v1/docs").status_code == 200


def test_the_size_cap_holds_for_json_bodies_too(participants: ParticipantFactory) -> None:
    client = participants("interpret")
    response = client.post("/instructions", json={"text": "x" * (MAX_BODY_BYTES + 10)})
    _assert_shape(response, 413, "payload_too_large")
    assert client.get("/instructions").json() == []
