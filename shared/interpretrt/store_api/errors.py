"""The store's exception hierarchy, shared by the API (which raises it) and the clients.

    StoreError               any failure the store reports; `status`, `code`, `message`, `details`
    ├── InvalidInput         400/413/415/422: the request was wrong, nothing was stored
    ├── Unauthorized         401: the internal token header is missing or wrong
    ├── NotFound             404: no such record (or route)
    ├── Conflict             409: the record is in a state that refuses the request
    └── Unavailable          the server could not be reached or answered 5xx

On the wire every error is `{"error": {"code": "...", "message": "...", "details": ...}}`; the
client turns that back into the matching class, so a worker catches `Conflict` whether the refusal
came from its own process or across HTTP.
"""

from __future__ import annotations

from typing import Any


class StoreError(Exception):
    """A failure the store reports, with the HTTP status it travels as."""

    status: int = 500
    default_code: str = "store_error"

    def __init__(self, message: str, *, code: str | None = None, details: Any = None,
                 status: int | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.code = code or self.default_code
        self.details = details
        if status is not None:
            self.status = status


class InvalidInput(StoreError):
    """The request was malformed or out of range; the message says what to send instead."""

    status = 422
    default_code = "invalid_input"


class Unauthorized(StoreError):
    """The internal token header was missing or did not match."""

    status = 401
    default_code = "unauthorized"


class NotFound(StoreError):
    """No record with that id (or no such route)."""

    status = 404
    default_code = "not_found"


class Conflict(StoreError):
    """The record exists but its state refuses the request (a job already running, ...)."""

    status = 409
    default_code = "conflict"


class Unavailable(StoreError):
    """The store could not be reached, or failed on its side (5xx)."""

    status = 503
    default_code = "unavailable"


def error_for_status(status: int, code: str, message: str, details: Any = None) -> StoreError:
    """The exception class that matches an HTTP status, built from an error envelope."""
    if status == 401:
        cls: type[StoreError] = Unauthorized
    elif status == 404:
        cls = NotFound
    elif status == 409:
        cls = Conflict
    elif 400 <= status < 500:
        cls = InvalidInput
    elif status >= 500:
        cls = Unavailable
    else:
        cls = StoreError
    return cls(message, code=code, details=details, status=status)
