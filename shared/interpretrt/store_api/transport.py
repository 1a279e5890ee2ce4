"""The async store client's transport: aiohttp's keep-alive client under httpx.

httpx's own async transport (httpcore on anyio) cost 2.7-3.1 ms of CPU per store call here,
most of a gateway read; aiohttp's connection pool and C parser, behind httpx's request and
response objects (`httpx_aiohttp.AiohttpTransport`), 1.6-1.8 ms (same run; docs/store.md).
The client's API, exceptions and timeouts stay httpx's.

What it adds to `AiohttpTransport`:
- at most `max_connections` requests in flight (the store serves a few at a time; the rest
  wait here rather than queue inside it) and idle connections dropped after 4 s, before
  uvicorn's keep-alive timeout (5 s) closes them from the other side;
- a connection the server dropped after the request went out is httpx's RemoteProtocolError
  (httpx_aiohttp calls it a ConnectError, which reads as "nothing was sent");
- a refused connection (a store restarting) is tried again twice with a short back-off, as
  httpx's `retries=2` did. Only a failure to connect is retried: nothing was sent. A request
  whose reused connection died is sent again by aiohttp itself only for idempotent methods
  (GET, HEAD, PUT, DELETE, ...), never a POST.
"""

from __future__ import annotations

import asyncio

import aiohttp
import httpx
from httpx_aiohttp import AiohttpTransport

#: Seconds an idle connection is kept: below uvicorn's default keep-alive timeout of 5 s.
IDLE_SECONDS = 4.0
CONNECT_RETRIES = 2


class StoreTransport(AiohttpTransport):
    """HTTP/1.1 with keep-alive over aiohttp, at most `max_connections` at once."""

    def __init__(self, max_connections: int = 16, retries: int = CONNECT_RETRIES) -> None:
        super().__init__(limits=httpx.Limits(max_connections=max_connections,
                                             max_keepalive_connections=max_connections,
                                             keepalive_expiry=IDLE_SECONDS),
                         trust_env=False)
        self.connect_retries = retries

    async def handle_async_request(self, request: httpx.Request) -> httpx.Response:
        for attempt in range(self.connect_retries + 1):
            try:
                return await super().handle_async_request(request)
            except httpx.ConnectError as exc:
                if isinstance(exc.__cause__, aiohttp.ServerDisconnectedError):
                    # sent, then the line dropped: httpx calls that a protocol error, not a
                    # failure to connect (which callers may safely retry)
                    raise httpx.RemoteProtocolError(str(exc), request=request) from exc
                refused = isinstance(exc.__cause__, aiohttp.ClientConnectorError)
                if not refused or attempt == self.connect_retries:
                    raise
            await asyncio.sleep(0.5 * attempt)  # as httpx's retries: at once, 0.5 s, 1 s
        raise AssertionError("unreachable")
