"""The one error shape of the public API and the handlers that produce it.

Every failure a client sees — a refused token, an unknown route, a wrong method, a body that does
not validate, a crash — arrives as `{"error": {"code", "message", "details"}}`. `ApiError` is what
route code raises; the handlers below translate FastAPI's and Starlette's own exceptions into the
same shape so that clients need one parser.
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from pydantic import BaseModel, ConfigDict, Field
from starlette.exceptions import HTTPException as StarletteHTTPException

from interpretrt.store.errors import StoreError, Unauthorized, Unavailable

log = logging.getLogger(__name__)

#: Machine-readable codes for the HTTP statuses Starlette raises by itself.
_STATUS_CODES = {
    400: "bad_request",
    401: "unauthorized",
    403: "forbidden",
    404: "not_found",
    405: "method_not_allowed",
    409: "conflict",
    413: "payload_too_large",
    415: "unsupported_media_type",
    422: "invalid_request",
    429: "too_many_requests",
    502: "upstream_error",
    503: "unavailable",
}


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


def error_response(status: int, code: str, message: str, details: Any = None,
                   headers: dict[str, str] | None = None) -> JSONResponse:
    body = {"error": {"code": code, "message": message, "details": details}}
    return JSONResponse(body, status_code=status, headers=headers)


#: The `responses=` entry routes use so that OpenAPI documents the error shape.
ERROR_RESPONSES: dict[int | str, dict[str, Any]] = {
    status: {"model": ErrorResponse, "description": code.replace("_", " ")}
    for status, code in _STATUS_CODES.items()
    if status in (401, 403, 404, 409, 413, 422)
}


async def _api_error(_: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, ApiError)
    return error_response(exc.status, exc.code, exc.message, exc.details)


async def _http_error(_: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    code = _STATUS_CODES.get(exc.status_code, "http_error")
    message = exc.detail if isinstance(exc.detail, str) else code.replace("_", " ")
    if exc.status_code == 404 and message == "Not Found":
        message = "no such route: check the path against /api/v1/docs"
    elif exc.status_code == 405:
        message = "this route does not take that HTTP method: see /api/v1/docs for the methods"
    return error_response(exc.status_code, code, message, headers=getattr(exc, "headers", None))


def _clean_validation_errors(errors: Any) -> list[dict[str, Any]]:
    # The raw errors may hold the offending input (bytes, ctx objects): keep what serialises.
    cleaned = []
    for item in errors:
        cleaned.append({
            "loc": [str(part) for part in item.get("loc", ())],
            "msg": str(item.get("msg", "")),
            "type": str(item.get("type", "")),
        })
    return cleaned


async def _validation_error(_: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    details = _clean_validation_errors(exc.errors())
    first = details[0] if details else {"loc": [], "msg": "invalid request"}
    where = ".".join(part for part in first["loc"] if part != "body") or "request"
    message = f"{where}: {first['msg']}"
    return error_response(422, "invalid_request", message, details)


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


async def _unhandled_error(_: Request, exc: Exception) -> JSONResponse:
    log.exception("unhandled error in the gateway", exc_info=exc)
    return error_response(500, "internal_error",
                          "the gateway failed on this request; the error is in its log")


def install_error_handlers(app: FastAPI) -> None:
    """Make every error of `app` use the one JSON shape."""
    app.add_exception_handler(ApiError, _api_error)
    app.add_exception_handler(StarletteHTTPException, _http_error)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(StoreError, _store_error)
    app.add_exception_handler(Exception, _unhandled_error)
