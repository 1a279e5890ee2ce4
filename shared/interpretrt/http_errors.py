"""The error envelope every InterPReT HTTP service answers with, and the handlers behind it.

A failure leaves a service as `{"error": {"code", "message", "details"}}` — the public gateway's
and the internal store's alike — so one parser serves every client. Each service installs these
handlers with its own name (for the crash message), its docs path (for "no such route") and its
code for an invalid request, then adds handlers for its own exception types.
This module must not import anything heavier than FastAPI: the store's image has no torch.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

log = logging.getLogger(__name__)

#: Machine-readable codes for the HTTP statuses Starlette raises by itself.
STATUS_CODES: Mapping[int, str] = {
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


def error_response(status: int, code: str, message: str, details: Any = None,
                   headers: Mapping[str, str] | None = None) -> JSONResponse:
    body = {"error": {"code": code, "message": message, "details": details}}
    return JSONResponse(body, status_code=status, headers=dict(headers) if headers else None)


def readable_validation_errors(errors: Any) -> list[dict[str, Any]]:
    """FastAPI's validation errors without what may not serialise (bytes, exception objects)."""
    return [{"loc": [str(part) for part in item.get("loc", ())],
             "msg": str(item.get("msg", "")),
             "type": str(item.get("type", ""))} for item in errors]


def validation_message(details: list[dict[str, Any]], docs_path: str) -> str:
    """One sentence naming the first field that was wrong and what was wrong with it."""
    first = details[0] if details else {"loc": [], "msg": "invalid request", "type": ""}
    where = ".".join(part for part in first["loc"] if part not in ("body", "query", "path"))
    if first.get("type") == "extra_forbidden":
        return f"unknown field {where!r}: remove it (see {docs_path} for the fields)"
    return f"{where or 'request'}: {first['msg']}"


def crash_response(service: str) -> JSONResponse:
    return error_response(500, "internal_error",
                          f"the {service} failed on this request; the error is in its log")


class CrashGuard:
    """Answer an unhandled exception with the 500 envelope and keep the connection usable.

    Starlette's outermost middleware sends the 500 and then raises the exception again, and
    uvicorn answers an exception by closing the connection: a keep-alive client (the gateway's
    pool to the store, a browser) that sends its next request on that connection gets a reset
    instead of an answer. This middleware ends the request itself, so nothing reaches uvicorn.
    Only an exception after the response started still closes the connection: a half-sent
    response cannot be finished any other way.
    """

    def __init__(self, app: ASGIApp, service: str) -> None:
        self.app = app
        self.service = service

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = False

        async def tracking_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, receive, tracking_send)
        except Exception as exc:
            if started:
                raise
            log.exception("unhandled error in the %s", self.service, exc_info=exc)
            await crash_response(self.service)(scope, receive, send)


def install_error_handlers(app: FastAPI, *, service: str, docs_path: str,
                           invalid_code: str = "invalid_request") -> None:
    """Give `app` the one error shape for routing, validation and unhandled errors.

    Call it after adding the app's other middleware: the crash guard it adds must be the
    outermost one, so that it also sees what they raise.
    """

    async def http_error(_: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, StarletteHTTPException)
        code = STATUS_CODES.get(exc.status_code, "http_error")
        message = exc.detail if isinstance(exc.detail, str) else code.replace("_", " ")
        if exc.status_code == 404 and message == "Not Found":
            message = f"no such route: check the path against {docs_path}"
        elif exc.status_code == 405:
            message = f"this route does not take that HTTP method: see {docs_path} for the methods"
        return error_response(exc.status_code, code, message,
                              headers=getattr(exc, "headers", None))

    async def validation_error(_: Request, exc: Exception) -> JSONResponse:
        assert isinstance(exc, RequestValidationError)
        details = readable_validation_errors(exc.errors())
        return error_response(422, invalid_code, validation_message(details, docs_path), details)

    async def unhandled_error(_: Request, exc: Exception) -> JSONResponse:
        log.exception("unhandled error in the %s", service, exc_info=exc)
        return crash_response(service)

    app.add_exception_handler(StarletteHTTPException, http_error)
    app.add_exception_handler(RequestValidationError, validation_error)
    app.add_exception_handler(Exception, unhandled_error)
    app.add_middleware(CrashGuard, service=service)
