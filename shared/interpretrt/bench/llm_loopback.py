"""A loopback chat-completions endpoint that answers after a fixed delay and counts the requests
it holds at once: a stand-in for a slow LLM, for `interpret bench restructure-load` and the tests
of a restructure worker's concurrency.

Every request to ``POST /v1/chat/completions`` waits `delay_s`, then gets one JSON completion whose
text is `reply` (a structure the restructurer's checks accept). `max_in_flight` is the most
requests the server held at the same moment; `requests` counts them all. With
`release_at_in_flight` the held requests are all answered as soon as that many are held at once
(a test of concurrency then need not guess a delay long enough for every request to arrive: a
worker that cannot hold that many calls waits out `delay_s` on each, and the count says so).
"""

from __future__ import annotations

import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

MODEL = "loopback-slow-llm"


def valid_reply() -> str:
    """A reply the restructure pipeline parses and checks: the offline restructurer's structure
    for one instruction, in the LLM's reply format."""
    from interpretrt.restructurer.offline import OfflineRestructurer

    return OfflineRestructurer(use_embedding=False).restructure(["stay in the middle"]).to_reply()


class SlowChatServer:
    """Use as ``with SlowChatServer(delay_s=3.0, reply=valid_reply()) as llm: llm.base_url``."""

    def __init__(self, delay_s: float, reply: str, host: str = "127.0.0.1",
                 release_at_in_flight: int | None = None) -> None:
        self.host = host
        self.delay_s = delay_s
        self.reply = reply
        self.release_at_in_flight = release_at_in_flight
        self.requests = 0
        self.in_flight = 0
        self.max_in_flight = 0
        self._lock = threading.Condition()
        self._released = False
        self._httpd = ThreadingHTTPServer((host, 0), self._handler())
        self._httpd.daemon_threads = True
        self._thread = threading.Thread(target=self._httpd.serve_forever, daemon=True,
                                        name="slow-chat-server")

    @property
    def base_url(self) -> str:
        return f"http://{self.host}:{self._httpd.server_address[1]}/v1"

    def __enter__(self) -> SlowChatServer:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()

    def _hold(self) -> None:
        """Count the request in, and wait `delay_s` (or until the release count is reached)."""
        with self._lock:
            self.requests += 1
            self.in_flight += 1
            self.max_in_flight = max(self.max_in_flight, self.in_flight)
            if self.release_at_in_flight is not None and \
                    self.in_flight >= self.release_at_in_flight:
                self._released = True
                self._lock.notify_all()
            self._lock.wait_for(lambda: self._released, timeout=self.delay_s)

    def _leave(self) -> None:
        with self._lock:
            self.in_flight -= 1

    def completion(self) -> dict[str, Any]:
        return {"id": "chatcmpl-loopback", "object": "chat.completion", "model": MODEL,
                "choices": [{"index": 0, "finish_reason": "stop",
                             "message": {"role": "assistant", "content": self.reply}}],
                "usage": {"prompt_tokens": 1, "completion_tokens": 1, "total_tokens": 2}}

    def _handler(self) -> type[BaseHTTPRequestHandler]:
        server = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, format: str, *args: Any) -> None:  # noqa: A002
                return  # one line per request would drown the bench's output

            def do_POST(self) -> None:  # noqa: N802 (http.server's naming)
                self.rfile.read(int(self.headers.get("Content-Length", "0")))
                if self.path.rstrip("/") != "/v1/chat/completions":
                    self._send(404, {"error": {"message": "no such route"}})
                    return
                try:
                    server._hold()
                    body = server.completion()
                finally:
                    server._leave()
                self._send(200, body)

            def _send(self, status: int, body: dict[str, Any]) -> None:
                data = json.dumps(body).encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                self.end_headers()
                self.wfile.write(data)

        return Handler
