"""The one error shape of the store's API and the handlers that produce it.

Every failure leaves as `{"error": {"code", "message", "details"}}`: the store's own `StoreError`s,
FastAPI's validation errors (422, naming the field), Starlette's 404/405, and crashes (500, the
traceback stays in the log). The client reads the same shape back into `StoreError` subclasses.
"""

from __future__ import annotations

import logging
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from interpretrt.store.errors import StoreError

log = logging.getLogger(__name__)

_STATUS_CODES = {400: "bad_request", 401: "unauthorized", 404: "not_found",
                 405: "method_not_allowed", 409: "conflict", 413: "payload_too_large",
                 415: "unsupported_media_type", 422: "invalid_input"}


def error_response(status: int, code: str, message: str, details: Any = None) -> JSONResponse:
    return JSONResponse({"error": {"code": code, "message": message, "details": details}},
                        status_code=status)


async def _store_error(_: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StoreError)
    return error_response(exc.status, exc.code, exc.message, exc.details)


async def _http_error(_: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StarletteHTTPException)
    code = _STATUS_CODES.get(exc.status_code, "http_error")
    message = exc.detail if isinstance(exc.detail, str) else code.replace("_", " ")
    if exc.status_code == 404 and message == "Not Found":
        message = "no such route in the store's API: see /docs for the routes"
    elif exc.status_code == 405:
        message = "this route does not take that HTTP method: see /docs"
    return error_response(exc.status_code, code, message)


def _readable(errors: Any) -> list[dict[str, Any]]:
    # Raw errors may carry the offending input (bytes, exception objects): keep what serialises.
    return [{"loc": [str(part) for part in item.get("loc", ())], "msg": str(item.get("msg", "")),
             "type": str(item.get("type", ""))} for item in errors]


async def _validation_error(_: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    details = _readable(exc.errors())
    first = details[0] if details else {"loc": [], "msg": "invalid request"}
    where = ".".join(part for part in first["loc"] if part not in ("body", "query", "path"))
    message = f"{where or 'request'}: {first['msg']}"
    if first.get("type") == "extra_forbidden":
        message = f"unknown field {where!r}: remove it (see /docs for the fields)"
    return error_response(422, "invalid_input", message, details)


async def _unhandled_error(_: Request, exc: Exception) -> JSONResponse:
    log.exception("unhandled error in the store", exc_info=exc)
    return error_response(500, "internal_error",
                          "the store failed on this request; the error is in its log")


def install_error_handlers(app: FastAPI) -> None:
    app.add_exception_handler(StoreError, _store_error)
    app.add_exception_handler(StarletteHTTPException, _http_error)
    app.add_exception_handler(RequestValidationError, _validation_error)
    app.add_exception_handler(Exception, _unhandled_error)
