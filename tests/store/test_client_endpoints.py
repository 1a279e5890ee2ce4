"""Both store clients share one definition per endpoint: the sync one returns the parsed reply,
the async one a coroutine of it; the request sent is the same."""

from __future__ import annotations

import asyncio
import inspect

import httpx

from interpretrt.store_api import schemas as s
from interpretrt.store_api.client import AsyncStoreClient, StoreClient

HEALTH = {"status": "ok", "database": "sqlite", "revision": None}


def test_the_sync_client_returns_the_reply_and_the_async_one_a_coroutine() -> None:
    seen: list[httpx.Request] = []

    def handler(request: httpx.Request) -> httpx.Response:
        seen.append(request)
        return httpx.Response(200, json=HEALTH)

    with StoreClient("http://store", "t", transport=httpx.MockTransport(handler)) as sync:
        assert sync.health() == s.Health(**HEALTH)

    async def run() -> s.Health:
        transport = httpx.MockTransport(handler)
        async with AsyncStoreClient("http://store", "t", transport=transport) as client:
            pending = client.health()
            assert inspect.iscoroutine(pending)
            return await pending

    assert asyncio.run(run()) == s.Health(**HEALTH)
    assert [(r.method, r.url.path) for r in seen] == [("GET", "/health")] * 2


def test_an_endpoint_keeps_its_name_and_docstring() -> None:
    client = StoreClient("http://store", "t")
    try:
        assert client.join.__name__ == "join"
        assert "join code" in (client.join.__doc__ or "")
        assert StoreClient.join.__doc__ == client.join.__doc__
    finally:
        client.close()
