"""A loopback HTTP server that speaks the OpenAI chat-completions protocol, for tests.

It listens on 127.0.0.1 (a free port) in a background thread and answers each POST to
``/v1/chat/completions`` with the next scripted `Reply`: a JSON completion or an SSE stream, an
error status with optional ``Retry-After``, a reply that arrives after a delay, a malformed body,
or a stream cut off midway. When the script runs out, the last reply repeats. Every request body
is recorded in `requests`.
"""

from __future__ import annotations

import json
import threading
import time
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any


@dataclass
class Reply:
    """One scripted answer."""

    text: str = ""
    status: int = 200
    stream: bool | None = None  # None: follow the request's "stream" flag
    delay_s: float = 0.0  # before the status line
    chunk_delay_s: float = 0.0  # between streamed chunks
    headers: dict[str, str] = field(default_factory=dict)
    raw_body: str | None = None  # sent as is (malformed replies)
    truncate: bool = False  # stop the stream halfway, without [DONE]
    chunk_size: int = 40


class ChatServer:
    """Start with ``with ChatServer([Reply(...), ...]) as server: server.base_url``."""

    def __init__(self, script: list[Reply] | None = None, model: str = "loopback-model") -> None:
        self.script = list(script or [Reply(text="hello")])
        self.model = model
        self.requests: list[dict[str, Any]] = []
        self.request_times: list[float] = []
        self._lock = threading.Lock()
        self._httpd = ThreadingHTTPServer(("127.0.0.1", 0), self._handler())
        self._httpd.daemon_threads = True
        self._thread = threading.Thread(target=self._httpd.serve_forever, daemon=True)

    @property
    def base_url(self) -> str:
        host, port = self._httpd.server_address[:2]
        return f"http://{host}:{port}/v1"

    def __enter__(self) -> ChatServer:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._httpd.shutdown()
        self._httpd.server_close()

    def next_reply(self, body: dict[str, Any]) -> Reply:
        with self._lock:
            self.requests.append(body)
            self.request_times.append(time.monotonic())
            if len(self.script) > 1:
                return self.script.pop(0)
            return self.script[0]

    def _handler(self) -> type[BaseHTTPRequestHandler]:
        server = self

        class Handler(BaseHTTPRequestHandler):
            protocol_version = "HTTP/1.1"

            def log_message(self, format: str, *args: Any) -> None:  # noqa: A002
                return  # keep test output quiet

            def do_POST(self) -> None:  # noqa: N802 (http.server's naming)
                length = int(self.headers.get("Content-Length", "0"))
                raw = self.rfile.read(length)
                if self.path.rstrip("/") != "/v1/chat/completions":
                    self._send(404, json.dumps({"error": {"message": "no such route"}}))
                    return
                body = json.loads(raw or b"{}")
                reply = server.next_reply(body)
                if reply.delay_s:
                    time.sleep(reply.delay_s)
                if reply.raw_body is not None:
                    self._send(reply.status, reply.raw_body, reply.headers)
                elif reply.status != 200:
                    error = {"error": {"message": reply.text or f"scripted {reply.status}"}}
                    self._send(reply.status, json.dumps(error), reply.headers)
                elif reply.stream if reply.stream is not None else body.get("stream"):
                    self._stream(reply)
                else:
                    self._send(200, json.dumps(server.completion(reply.text)), reply.headers)

            def _send(self, status: int, text: str, headers: dict[str, str] | None = None
                      ) -> None:
                data = text.encode()
                self.send_response(status)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(data)))
                for key, value in (headers or {}).items():
                    self.send_header(key, value)
                self.end_headers()
                self.wfile.write(data)

            def _stream(self, reply: Reply) -> None:
                self.send_response(200)
                self.send_header("Content-Type", "text/event-stream")
                self.send_header("Cache-Control", "no-cache")
                self.send_header("Connection", "close")
                self.end_headers()
                pieces = [reply.text[i:i + reply.chunk_size]
                          for i in range(0, len(reply.text), reply.chunk_size)]
                if reply.truncate:
                    pieces = pieces[: max(1, len(pieces) // 2)]
                self._event(": keep-alive")
                for piece in pieces:
                    chunk = {"id": "chatcmpl-loopback", "object": "chat.completion.chunk",
                             "model": server.model,
                             "choices": [{"index": 0, "delta": {"content": piece},
                                          "finish_reason": None}]}
                    self._event("data: " + json.dumps(chunk))
                    if reply.chunk_delay_s:
                        time.sleep(reply.chunk_delay_s)
                if not reply.truncate:
                    final = {"id": "chatcmpl-loopback", "object": "chat.completion.chunk",
                             "model": server.model,
                             "choices": [{"index": 0, "delta": {}, "finish_reason": "stop"}]}
                    self._event("data: " + json.dumps(final))
                    self._event("data: [DONE]")
                self.close_connection = True

            def _event(self, line: str) -> None:
                self.wfile.write((line + "\n\n").encode())
                self.wfile.flush()

        return Handler

    def completion(self, text: str) -> dict[str, Any]:
        return {"id": "chatcmpl-loopback", "object": "chat.completion", "model": self.model,
                "choices": [{"index": 0, "finish_reason": "stop",
                             "message": {"role": "assistant", "content": text}}],
                "usage": {"prompt_tokens": 1, "completion_tokens": 1, "total_tokens": 2}}
