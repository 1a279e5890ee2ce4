"""`StoreTransport` against a loopback HTTP/1.1 server written here, whose misbehaviour each
test chooses: connections kept and reused, a kept connection the server dropped, `Connection:
close`, chunked bodies, refused connections, silence, and the cap on connections at once."""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field

import httpx
import pytest

from interpretrt.launcher.ports import free_port
from interpretrt.store_api.client import AsyncStoreClient
from interpretrt.store_api.errors import Unavailable
from interpretrt.store_api.transport import StoreTransport

#: (request number on this connection, method, body) -> raw response bytes, or None to hang up.
Answer = Callable[[int, str, bytes], Awaitable[bytes | None]]


def ok(body: bytes = b"ok", extra: bytes = b"") -> bytes:
    return b"HTTP/1.1 200 OK\r\nContent-Length: %d\r\n%s\r\n%s" % (len(body), extra, body)


@dataclass
class Server:
    answer: Answer
    connections: int = 0
    open_now: int = 0
    most_open: int = 0
    requests: list[tuple[str, bytes]] = field(default_factory=list)

    async def handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self.connections += 1
        self.open_now += 1
        self.most_open = max(self.most_open, self.open_now)
        try:
            for number in range(1, 1000):
                head = await reader.readuntil(b"\r\n\r\n")
                lines = head.decode().split("\r\n")
                length = next((int(line.split(":")[1]) for line in lines
                               if line.lower().startswith("content-length:")), 0)
                body = await reader.readexactly(length)
                method = lines[0].split()[0]
                self.requests.append((method, body))
                reply = await self.answer(number, method, body)
                if reply is None:
                    return
                writer.write(reply)
                await writer.drain()
        except (asyncio.IncompleteReadError, ConnectionError):
            return
        finally:
            self.open_now -= 1
            writer.close()


async def _serve(answer: Answer, scenario: Callable[[str, Server], Awaitable[None]]) -> Server:
    state = Server(answer)
    server = await asyncio.start_server(state.handle, "127.0.0.1", 0)
    port = server.sockets[0].getsockname()[1]
    try:
        await scenario(f"http://127.0.0.1:{port}", state)
    finally:
        server.close()
    return state


def _client(url: str, max_connections: int = 16) -> httpx.AsyncClient:
    return httpx.AsyncClient(base_url=url, timeout=5.0,
                             transport=StoreTransport(max_connections=max_connections))


async def _always_ok(number: int, method: str, body: bytes) -> bytes:
    return ok(b"%s %d %s" % (method.encode(), number, body))


def test_requests_share_one_kept_alive_connection() -> None:
    async def scenario(url: str, _: Server) -> None:
        async with _client(url) as client:
            replies = [(await client.get("/a")).text for _ in range(3)]
            posted = await client.post("/b", json={"x": 1})
        assert replies == ["GET 1 ", "GET 2 ", "GET 3 "]
        assert posted.text == 'POST 4 {"x":1}'

    assert asyncio.run(_serve(_always_ok, scenario)).connections == 1


def test_a_get_is_sent_again_when_the_server_dropped_the_kept_connection() -> None:
    async def hang_up_on_the_second(number: int, method: str, body: bytes) -> bytes | None:
        return None if number == 2 else ok(b"fine")

    async def scenario(url: str, _: Server) -> None:
        async with _client(url) as client:
            assert (await client.get("/one")).text == "fine"
            assert (await client.get("/two")).text == "fine"  # on a fresh connection

    served = asyncio.run(_serve(hang_up_on_the_second, scenario))
    assert served.connections == 2 and len(served.requests) == 3


def test_a_post_is_never_sent_twice() -> None:
    async def hang_up_on_the_second(number: int, method: str, body: bytes) -> bytes | None:
        return None if number == 2 else ok()

    async def scenario(url: str, _: Server) -> None:
        async with _client(url) as client:
            await client.post("/jobs", json={"n": 1})
            with pytest.raises(httpx.RemoteProtocolError):
                await client.post("/jobs", json={"n": 2})

    served = asyncio.run(_serve(hang_up_on_the_second, scenario))
    assert [body for _, body in served.requests] == [b'{"n":1}', b'{"n":2}']


def test_connection_close_is_honoured() -> None:
    async def closing(number: int, method: str, body: bytes) -> bytes:
        return ok(b"bye", b"Connection: close\r\n")

    async def scenario(url: str, _: Server) -> None:
        async with _client(url) as client:
            assert [(await client.get("/")).text for _ in range(2)] == ["bye", "bye"]

    assert asyncio.run(_serve(closing, scenario)).connections == 2


def test_chunked_and_empty_bodies_are_read_whole() -> None:
    async def chunked(number: int, method: str, body: bytes) -> bytes:
        if number == 1:
            return (b"HTTP/1.1 200 OK\r\nTransfer-Encoding: chunked\r\n\r\n"
                    b"5\r\nhello\r\n6\r\n world\r\n0\r\n\r\n")
        return b"HTTP/1.1 204 No Content\r\n\r\n"

    async def scenario(url: str, _: Server) -> None:
        async with _client(url) as client:
            assert (await client.get("/")).text == "hello world"
            empty = await client.delete("/")
            assert (empty.status_code, empty.content) == (204, b"")

    assert asyncio.run(_serve(chunked, scenario)).connections == 1


def test_no_more_connections_than_allowed_are_open_at_once() -> None:
    async def slow(number: int, method: str, body: bytes) -> bytes:
        await asyncio.sleep(0.05)
        return ok()

    async def scenario(url: str, _: Server) -> None:
        async with _client(url, max_connections=2) as client:
            replies = await asyncio.gather(*(client.get(f"/{i}") for i in range(8)))
        assert [reply.status_code for reply in replies] == [200] * 8

    served = asyncio.run(_serve(slow, scenario))
    assert served.most_open <= 2 and len(served.requests) == 8


def test_silence_is_a_read_timeout() -> None:
    async def silent(number: int, method: str, body: bytes) -> bytes:
        await asyncio.sleep(30)
        return ok()

    async def scenario(url: str, _: Server) -> None:
        async with httpx.AsyncClient(base_url=url, transport=StoreTransport(),
                                     timeout=httpx.Timeout(5.0, read=0.2)) as client:
            with pytest.raises(httpx.ReadTimeout):
                await client.get("/")

    asyncio.run(_serve(silent, scenario))


def test_a_refused_connection_is_an_unavailable_store() -> None:
    async def scenario() -> None:
        async with AsyncStoreClient(f"http://127.0.0.1:{free_port()}", "token") as store:
            await store.health()

    with pytest.raises(Unavailable, match="cannot reach the store"):
        asyncio.run(scenario())


def test_the_async_client_uses_it_for_http_only() -> None:
    plain = AsyncStoreClient("http://127.0.0.1:1", "token")
    secure = AsyncStoreClient("https://store.example", "token")
    assert isinstance(plain._http._transport, StoreTransport)
    assert isinstance(secure._http._transport, httpx.AsyncHTTPTransport)
    asyncio.run(plain.aclose())
    asyncio.run(secure.aclose())
