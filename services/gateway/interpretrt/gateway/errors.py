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
from interpretrt.store.errors import StoreError, Unauthorized, Unavailable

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

    def __init__(self, status: int, code: str, message: str, details: Any = None) -> None:
        super().__init__(message)
        self.status = status
        self.code = code
        self.message = message
        self.details = details


#: The `responses=` entry routes use so that OpenAPI documents the error shape.
ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    status: {"model": ErrorResponse, "description": code.replace("_", " ")}
    for status, code in STATUS_CODES.items()
    if status in (401, 403, 404, 409, 413, 422)
}


async def _api_error(_: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, ApiError)
    return error_response(exc.status, exc.code, exc.message, exc.details)


async def _store_error(_: Request, exc: Exception) -> JSONResponse:
    # The store's refusals reach the client with their own message; a store that refuses the
    # gateway's token, or does not answer, is the deployment's fault, not the client's.
    assert isinstance(exc, StoreError)
    if isinstance(exc, Unauthorized | Unavailable):
        log.error("store error: %s", exc.message)
        return error_response(503, "unavailable",
                              "the session store is not reachable from the gateway; try again "
                              "in a moment")
    status = exc.status if 400 <= exc.status < 500 else 502
    return error_response(status, exc.code, exc.message, exc.details)


def install_error_handlers(app: FastAPI) -> None:
    """Make every error of `app` use the one JSON shape."""
    install_common_handlers(app, service="gateway", docs_path="/api/v1/docs")
    app.add_exception_handler(ApiError, _api_error)
    app.add_exception_handler(StoreError, _store_error)
