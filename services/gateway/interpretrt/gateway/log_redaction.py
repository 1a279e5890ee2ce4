"""Secrets never reach the logs: a browser's live drive carries the participant token in its URL
(`/api/v1/drive?token=...`, WebSockets cannot send headers), and uvicorn logs every request
line. This filter rewrites any `token=` query value to `token=<redacted>` in each record before
a handler sees it."""

from __future__ import annotations

import logging
import re

_SECRET_QUERY = re.compile(r"(?i)\b((?:access_)?token|key)=[^&\s\"']+")
REDACTED = r"\1=<redacted>"


def redact(text: str) -> str:
    return _SECRET_QUERY.sub(REDACTED, text)


class RedactSecrets(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.msg, str):
            record.msg = redact(record.msg)
        if isinstance(record.args, tuple):
            record.args = tuple(redact(arg) if isinstance(arg, str) else arg
                                for arg in record.args)
        return True


#: The loggers that write request lines or connection notes (uvicorn's WebSocket "open" line).
LOGGERS = ("uvicorn.access", "uvicorn.error", "uvicorn")


def install() -> None:
    for name in LOGGERS:
        logger = logging.getLogger(name)
        if not any(isinstance(item, RedactSecrets) for item in logger.filters):
            logger.addFilter(RedactSecrets())
