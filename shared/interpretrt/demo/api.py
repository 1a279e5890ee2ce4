"""Synchronous clients of the gateway's REST API for scripts: the demo driver and the load bench.

`GatewayApi` holds one httpx client per credential; its methods raise `ApiFailure` carrying the
gateway's error envelope, so a script can print what went wrong in the gateway's own words.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import httpx
from httpx_sse import connect_sse

from interpretrt.jobs.event_stream import frame_data, parse_frame


class ApiFailure(RuntimeError):
    """The gateway refused a request: status, error code and message from its error body."""

    def __init__(self, status: int, code: str, message: str) -> None:
        super().__init__(f"{status} {code}: {message}")
        self.status = status
        self.code = code
        self.message = message


def _checked(response: httpx.Response) -> Any:
    if response.status_code >= 400:
        try:
            error = response.json()["error"]
            code, message = str(error["code"]), str(error["message"])
        except (ValueError, KeyError, TypeError):
            code, message = "http_error", response.text[:300]
        raise ApiFailure(response.status_code, code, message)
    if response.headers.get("content-type", "").startswith("application/json"):
        return response.json()
    return response.content


class GatewayApi:
    """One credential's view of the gateway (`/api/v1` is added to every path)."""

    def __init__(self, url: str, secret: str | None = None, timeout_s: float = 60.0) -> None:
        headers = {"Authorization": f"Bearer {secret}"} if secret else {}
        self.url = url.rstrip("/")
        self.http = httpx.Client(base_url=self.url + "/api/v1", headers=headers,
                                 timeout=timeout_s)

    def close(self) -> None:
        self.http.close()

    def get(self, path: str, **params: Any) -> Any:
        return _checked(self.http.get(path, params=params or None))

    def post(self, path: str, body: Any = None, content: bytes | None = None) -> Any:
        if content is not None:
            return _checked(self.http.post(path, content=content,
                                           headers={"Content-Type": "application/octet-stream"}))
        return _checked(self.http.post(path, json=body))

    def patch(self, path: str, body: dict[str, Any]) -> Any:
        return _checked(self.http.patch(path, json=body))

    def events(self, job_id: str, timeout_s: float = 900.0) -> Iterator[tuple[str, dict[str, Any]]]:
        """The job's Server-Sent Events as `(event, JSON data)` until the stream ends, each
        checked against its model (`MalformedEvent` on one that does not fit)."""
        with connect_sse(self.http, "GET", f"/jobs/{job_id}/events",
                         timeout=httpx.Timeout(10.0, read=timeout_s)) as source:
            if source.response.status_code >= 400:
                source.response.read()
                _checked(source.response)
            for event in source.iter_sse():
                if event.data:  # a block with only `retry:` or `id:` carries no event
                    yield event.event, frame_data(parse_frame(event.event, event.data))


def gateway_answers(url: str) -> bool:
    try:
        return httpx.get(url.rstrip("/") + "/health", timeout=2.0).status_code == 200
    except httpx.TransportError:
        return False
