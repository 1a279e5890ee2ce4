"""The errors of the restructurer, in one place.

    RestructurerError
    ├── ProviderError            the LLM endpoint did not give a usable reply
    │   ├── ProviderTimeout          no reply within the timeout, after every retry
    │   ├── ProviderRateLimited      still 429 after every retry
    │   ├── ProviderHTTPError        a status the endpoint will not change its mind about
    │   └── ProviderProtocolError    a reply that is not chat-completions JSON / SSE
    └── RestructureFailed        the pipeline gave up: one sentence for the experimenter

Messages are meant to be read by an experimenter who does not read Python.
"""

from __future__ import annotations


class RestructurerError(Exception):
    """Base of every error this package raises on purpose."""


class ProviderError(RestructurerError, RuntimeError):
    """The LLM endpoint did not give a usable reply."""


class ProviderTimeout(ProviderError):
    """No complete reply arrived within the timeout, on every try."""


class ProviderRateLimited(ProviderError):
    """The endpoint kept answering 429 (too many requests)."""


class ProviderHTTPError(ProviderError):
    """The endpoint answered with an error status that retrying will not fix (or 5xx to the end)."""

    def __init__(self, message: str, status: int) -> None:
        super().__init__(message)
        self.status = status


class ProviderProtocolError(ProviderError):
    """The reply was not valid chat-completions JSON or was a stream cut off midway."""


class RestructureFailed(RestructurerError):
    """The instructions could not be turned into a working structure.

    ``str(error)`` is one sentence for the experimenter; ``attempts`` is how many replies were
    tried and ``audit`` holds what was sent and received.
    """

    def __init__(self, message: str, attempts: int = 0, audit: list[dict] | None = None) -> None:
        super().__init__(message)
        self.attempts = attempts
        self.audit = audit or []
