"""The one error shape of the store's API and the handlers that produce it.

Every failure leaves as `{"error": {"code", "message", "details"}}`: the store's own `StoreError`s
here; FastAPI's validation errors (422, naming the field), Starlette's 404/405 and crashes (500,
the traceback stays in the log) from `interpretrt.http_errors`, shared with the gateway. The
client reads the same shape back into `StoreError` subclasses.
"""

from __future__ import annotations

from fastapi import FastAPI, Request
from fastapi.responses import JSONResponse

from interpretrt.http_errors import error_response
from interpretrt.http_errors import install_error_handlers as install_common_handlers
from interpretrt.store_api.errors import StoreError


async def _store_error(_: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, StoreError)
    return error_response(exc.status, exc.code, exc.message, exc.details)


def install_error_handlers(app: FastAPI) -> None:
    install_common_handlers(app, service="store", docs_path="/docs", invalid_code="invalid_input")
    app.add_exception_handler(StoreError, _store_error)
