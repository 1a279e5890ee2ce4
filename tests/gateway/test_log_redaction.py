"""Participant tokens never reach the gateway's log, even with the access log on at INFO: the
live drive's `?token=` (browsers cannot send headers on a WebSocket) is written redacted."""

from __future__ import annotations

import logging

import httpx
import pytest
from websockets.sync.client import connect

from interpretrt.gateway.log_redaction import RedactSecrets, redact
from interpretrt.launcher.ports import free_port
from tests.gateway.conftest import ParticipantFactory, System


def test_redact_hides_token_values_only() -> None:
    line = 'GET /api/v1/drive?token=abc.DEF-123&x=1 HTTP/1.1 "token=zz"'
    assert redact(line) == 'GET /api/v1/drive?token=<redacted>&x=1 HTTP/1.1 "token=<redacted>"'
    assert redact("/api/v1/studies?limit=5") == "/api/v1/studies?limit=5"
    record = logging.LogRecord("uvicorn.access", logging.INFO, __file__, 1,
                               '%s - "%s %s"', ("127.0.0.1", "GET", "/drive?token=s3cret"), None)
    RedactSecrets().filter(record)
    assert "s3cret" not in record.getMessage()


@pytest.mark.slow
def test_the_access_log_never_holds_a_token(system: System, simulator: str,
                                            participants: ParticipantFactory) -> None:
    client = participants("interpret")
    token: str = client.token  # type: ignore[attr-defined]
    process = system.gateway()
    process.port = free_port()
    process.url = f"http://127.0.0.1:{process.port}"
    process.log_path = system.tmp / "gateway-access-log.log"
    process.env.update({"INTERPRET_GATEWAY_PORT": str(process.port),
                        "INTERPRET_GATEWAY_LOG_LEVEL": "info",
                        "INTERPRET_GATEWAY_ACCESS_LOG": "true"})
    with process:
        httpx.get(f"{process.url}/api/v1/me?token={token}")
        httpx.get(f"{process.url}/api/v1/me", headers={"Authorization": f"Bearer {token}"})
        url = process.url.replace("http://", "ws://") + f"/api/v1/drive?token={token}"
        with connect(url) as ws:
            ws.close()
        log = process.log_path.read_text()
    assert "/api/v1/me" in log and "/api/v1/drive" in log, log  # the lines are there
    assert token not in log
    assert "token=<redacted>" in log
