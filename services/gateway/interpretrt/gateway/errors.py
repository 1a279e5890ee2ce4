"""The one error shape of the public API and the handlers that produce it.

Every failure a client sees — a refused token, an unknown route, a wrong method, a body that does
not validate, a crash — arrives as `{"error": {"code", "message", "details"}}`. `ApiError` is what
route code raises; FastAPI's and Starlette's own exceptions get the same shape from
`interpretrt.http_errors`, shared with the store, so that clients need one parser.
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field

from interpretrt.http_errors import STATUS_CODES, error_response
from interpretrt.http_errors import install_error_handlers as install_common_handlers
from interpretrt.store_api.client import UNREACHABLE
from interpretrt.store_api.errors import StoreError, Unauthorized, Unavailable

log = logging.getLogger(__name__)

class ErrorBody(BaseModel):
    """What went wrong, for a program (`code`) and for a person (`message`)."""

    model_config = ConfigDict(extra="forbid")
    code: str = Field(examples=["not_found"])
    message: str = Field(examples=["no instruction 42 for this participant"])
    details: Any = Field(default=None, examples=[None])


class ErrorResponse(BaseModel):
    """The envelope of every error response."""

    model_config = ConfigDict(extra="forbid")
    error: ErrorBody


class ApiError(Exception):
    """An error a client can act on: raise it from a route with the status and a clear message."""

    def __init__(self, status: int, code: str, message: str, details: Any = None,
                 headers: dict[str, str] | None = None) -> None:
        super().__init__(message)
        self.status = status
        self.code = code
        self.message = message
        self.details = details
        self.headers = headers


#: The `responses=` entry routes use so that OpenAPI documents the error shape.
ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    status: {"model": ErrorResponse, "description": code.replace("_", " ")}
    for status, code in STATUS_CODES.items()
    if status in (401, 403, 404, 409, 413, 422, 429, 502, 503)
}


async def _api_error(_: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, ApiError)
    return error_response(exc.status, exc.code, exc.message, exc.details, headers=exc.headers)


def store_failure(exc: StoreError) -> ApiError | None:
    """What the client is told when the store could not serve the gateway (None: the store
    refused the request itself, and its 4xx and message are the client's to read).

    A store that does not answer is a 503 that says so; a store that answered with a 5xx failed
    on this request (a 502 saying that, the error being in the store's log); a store that refuses
    the gateway's own token is a deployment mistake (503, named as such). Each tells the truth,
    none of them blames the client, and none passes the store's internals on.
    """
    if isinstance(exc, Unauthorized):
        log.error("the store refuses the gateway's token: %s", exc.message)
        return ApiError(503, "unavailable", "the gateway is not allowed into the session store "
                        "(its INTERPRET_STORE_TOKEN is wrong): tell the experimenter")
    if isinstance(exc, Unavailable) and exc.code == UNREACHABLE:
        log.error("store unreachable: %s", exc.message)
        return ApiError(503, "unavailable", "the session store does not answer the gateway; "
                        "try again in a moment")
    if not 400 <= exc.status < 500:
        log.error("store failed (HTTP %s, %s): %s", exc.status, exc.code, exc.message)
        return ApiError(502, "store_error", f"the session store failed on this request (HTTP "
                        f"{exc.status}); its log has the error. Try again, and tell the "
                        "experimenter if it keeps failing", {"store_status": exc.status})
    return None


def queue_unavailable() -> ApiError:
    """The answer when the job queue does not answer and nothing was started."""
    return ApiError(503, "queue_unavailable", "the job queue does not answer right now, so "
                    "nothing was started: try again in a moment", {"retry_after_s": 5})


async def _store_error(_: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StoreError)
    failure = store_failure(exc)
    if failure is not None:
        return error_response(failure.status, failure.code, failure.message, failure.details)
    return error_response(exc.status, exc.code, exc.message, exc.details)


def install_error_handlers(app: FastAPI) -> None:
    """Make every error of `app` use the one JSON shape."""
    install_common_handlers(app, service="gateway", docs_path="/api/v1/docs")
    app.add_exception_handler(ApiError, _api_error)
    app.add_exception_handler(StoreError, _store_error)
