"""The simulated participants' and the experimenter's async client of the gateway's REST API.

Every call names who makes it and at which step of the protocol, so a refusal reads as "S07-gamer
(participant 12): teaching, trial 2 train-and-test: 409 job_active: ..." — the server's own words
with the context needed to find it in the logs. Every call has a timeout, and running into it
says what was waited for.
"""

from __future__ import annotations

import asyncio
from typing import Any

import httpx

API = "/api/v1"
#: Answers worth another try after a pause: the server (or what it called) failed or timed out.
RETRY_STATUSES = (500, 502, 503, 504)
#: A sandbox failure of the simulator that the gateway passes on as a 422 `invalid_start`
#: although the start was fine (see `server_side`).
SANDBOX_FAILURE = "The sandboxed process"


def server_side(failure: StepFailed) -> bool:
    """Whether the server, not the request, failed: no answer, a 5xx, or (a workaround until
    the gateway tells them apart) a sandbox crash of the simulator reported as a bad start."""
    if failure.status is None or failure.status in RETRY_STATUSES:
        return True
    return failure.status == 422 and SANDBOX_FAILURE in failure.message


class StepFailed(RuntimeError):
    """A step of the protocol failed: who, which step, and the server's status and message."""

    def __init__(self, who: str, step: str, message: str, status: int | None = None,
                 code: str | None = None) -> None:
        where = f"{status} {code}: " if status is not None else ""
        super().__init__(f"{who}: {step}: {where}{message}")
        self.who = who
        self.step = step
        self.message = message
        self.status = status
        self.code = code


def error_of(response: httpx.Response) -> tuple[str, str]:
    """(code, message) from the gateway's error envelope, or from the raw body."""
    try:
        error = response.json()["error"]
        return str(error["code"]), str(error["message"])
    except (ValueError, KeyError, TypeError):
        return "http_error", response.text[:300]


class ApiClient:
    """One credential's calls to `/api/v1`; `who` names the caller in every error."""

    def __init__(self, base_url: str, who: str, token: str | None = None,
                 timeout_s: float = 120.0) -> None:
        headers = {"Authorization": f"Bearer {token}"} if token else {}
        self.base_url = base_url.rstrip("/")
        self.who = who
        self.token = token
        self.timeout_s = timeout_s
        self.http = httpx.AsyncClient(base_url=self.base_url + API, headers=headers,
                                      timeout=timeout_s,
                                      limits=httpx.Limits(max_connections=20))

    async def aclose(self) -> None:
        await self.http.aclose()

    async def call(self, step: str, method: str, path: str, *, json: Any = None,
                   content: bytes | None = None, params: dict[str, Any] | None = None,
                   headers: dict[str, str] | None = None) -> Any:
        """The JSON (or bytes) of a 2xx answer; `StepFailed` for anything else."""
        return await self._once(step, method, path, json=json, content=content, params=params,
                                headers=headers)

    async def call_with_retries(self, step: str, method: str, path: str, *, tries: int,
                                pause_s: float, retried: list[str], json: Any = None) -> Any:
        """`call`, tried again after a pause (n x `pause_s` before the n-th retry) when the
        server failed (5xx) or did not answer, as a person clicks again; each failure that was
        retried is appended to `retried`."""
        for attempt in range(1, tries + 1):
            try:
                return await self._once(step, method, path, json=json)
            except StepFailed as failure:
                if not server_side(failure) or attempt == tries:
                    raise
                retried.append(str(failure))
                await asyncio.sleep(pause_s * attempt)
        raise AssertionError("unreachable")

    async def _once(self, step: str, method: str, path: str, *, json: Any = None,
                    content: bytes | None = None, params: dict[str, Any] | None = None,
                    headers: dict[str, str] | None = None) -> Any:
        try:
            response = await self.http.request(method, path, json=json, content=content,
                                               params=params, headers=headers)
        except httpx.TimeoutException:
            raise StepFailed(self.who, step, f"no answer to {method} {API}{path} within "
                             f"{self.timeout_s:.0f} s") from None
        except httpx.TransportError as error:
            raise StepFailed(self.who, step, f"{method} {API}{path} could not reach the gateway: "
                             f"{error!r}") from None
        if response.status_code >= 400:
            code, message = error_of(response)
            raise StepFailed(self.who, step, f"{method} {API}{path}: {message}",
                             response.status_code, code)
        if response.headers.get("content-type", "").startswith("application/json"):
            return response.json()
        return response.content

    async def get(self, step: str, path: str, **params: Any) -> Any:
        return await self.call(step, "GET", path, params=params or None)

    async def post(self, step: str, path: str, body: Any = None) -> Any:
        return await self.call(step, "POST", path, json=body)

    async def patch(self, step: str, path: str, body: dict[str, Any]) -> Any:
        return await self.call(step, "PATCH", path, json=body)

    async def upload(self, step: str, path: str, data: bytes) -> Any:
        return await self.call(step, "POST", path, content=data,
                               headers={"Content-Type": "application/octet-stream"})
