"""The `openai` provider: any OpenAI-compatible chat-completions endpoint over httpx.

Works with OpenAI itself, vLLM, Ollama and llama.cpp's server: it POSTs ``{base_url}/chat/
completions`` with the messages and reads either one JSON reply or, when streaming, the SSE
``data:`` chunks up to ``data: [DONE]``. A 429, a 5xx, a timeout or a dropped connection is
retried with exponential backoff (a ``Retry-After`` header wins); other errors are final. Every
try is kept in an audit list (request body, status, reply text, timing) so an experimenter can see
exactly what was asked and answered. This module knows nothing of structures or validation.
"""

from __future__ import annotations

import json
import random
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from email.utils import parsedate_to_datetime
from typing import Any

import httpx

from interpretrt.restructurer.errors import (
    ProviderError,
    ProviderHTTPError,
    ProviderProtocolError,
    ProviderRateLimited,
    ProviderTimeout,
)
from interpretrt.restructurer.settings import LLMSettings

Progress = Callable[[int], None]  # called with the number of characters received so far
RETRY_STATUSES = frozenset({408, 409, 425, 429, 500, 502, 503, 504})


@dataclass
class ChatReply:
    """The text of one completed reply and the audit of every try it took."""

    text: str
    model: str
    tries: int
    audit: list[dict[str, Any]] = field(default_factory=list)


class OpenAIChatProvider:
    """Send a chat to an OpenAI-compatible endpoint and return the reply's text."""

    name = "openai"

    def __init__(self, settings: LLMSettings | None = None,
                 sleep: Callable[[float], None] = time.sleep,
                 uniform: Callable[[float, float], float] = random.uniform) -> None:
        self.settings = settings or LLMSettings()
        self._sleep = sleep
        self._uniform = uniform

    @property
    def model(self) -> str:
        return self.settings.model

    def url(self) -> str:
        return self.settings.base_url.rstrip("/") + "/chat/completions"

    def request_body(self, messages: Sequence[dict[str, str]]) -> dict[str, Any]:
        body: dict[str, Any] = {"model": self.settings.model, "messages": list(messages),
                                "stream": self.settings.stream}
        if self.settings.temperature is not None:
            body["temperature"] = self.settings.temperature
        return body

    def _headers(self) -> dict[str, str]:
        headers = {"Content-Type": "application/json", "Accept": "application/json"}
        if self.settings.stream:
            headers["Accept"] = "text/event-stream"
        key = self.settings.api_key.get_secret_value()
        if key:
            headers["Authorization"] = f"Bearer {key}"
        return headers

    def chat(self, messages: Sequence[dict[str, str]], progress: Progress | None = None
             ) -> ChatReply:
        """The reply to ``messages``; raises a `ProviderError` subclass when none comes."""
        body = self.request_body(messages)
        audit: list[dict[str, Any]] = []
        attempts = self.settings.max_retries + 1
        last: ProviderError | None = None
        with httpx.Client(timeout=self._timeout()) as client:
            for attempt in range(1, attempts + 1):
                entry: dict[str, Any] = {"attempt": attempt, "url": self.url(), "request": body,
                                         "started": time.time()}
                audit.append(entry)
                try:
                    text, model = self._one_try(client, body, entry, progress)
                    return ChatReply(text=text, model=model, tries=attempt, audit=audit)
                except _Retryable as exc:
                    last = exc.error
                    entry["error"] = str(exc.error)
                    if attempt == attempts:
                        break
                    delay = self._delay(attempt, exc.retry_after)
                    entry["retry_in_s"] = delay
                    self._sleep(delay)
                except ProviderError as exc:
                    entry["error"] = str(exc)
                    exc.audit = audit  # type: ignore[attr-defined]  # the tries, for the caller's log
                    raise
                finally:
                    entry["seconds"] = round(time.time() - entry["started"], 3)
        assert last is not None
        last.audit = audit  # type: ignore[attr-defined]  # as above
        raise last

    def _timeout(self) -> httpx.Timeout:
        t = self.settings.timeout_s
        return httpx.Timeout(t, connect=min(t, 10.0))

    def _delay(self, attempt: int, retry_after: float | None) -> float:
        if retry_after is not None:  # the server said when: no jitter
            return min(max(retry_after, 0.0), self.settings.max_backoff_s)
        jitter = self.settings.backoff_jitter
        wait = self.settings.backoff_s * 2 ** (attempt - 1) * self._uniform(1 - jitter, 1 + jitter)
        return min(wait, self.settings.max_backoff_s)

    def _one_try(self, client: httpx.Client, body: dict[str, Any], entry: dict[str, Any],
                 progress: Progress | None) -> tuple[str, str]:
        deadline = time.monotonic() + self.settings.timeout_s
        try:
            with client.stream("POST", self.url(), json=body, headers=self._headers()) as resp:
                entry["status"] = resp.status_code
                if resp.status_code != 200:
                    resp.read()
                    entry["response"] = resp.text[:4000]
                    raise self._status_error(resp)
                content_type = resp.headers.get("content-type", "")
                if "text/event-stream" in content_type:
                    text, model = self._read_stream(resp, entry, progress, deadline)
                else:
                    resp.read()
                    entry["response"] = resp.text
                    text, model = _parse_completion(resp.text)
                    if progress is not None:
                        progress(len(text))
        except httpx.TimeoutException as exc:
            raise _Retryable(ProviderTimeout(
                f"The language model at {self.settings.base_url} did not answer within "
                f"{self.settings.timeout_s:g} s.")) from exc
        except (httpx.RemoteProtocolError, httpx.ReadError, httpx.ConnectError) as exc:
            raise _Retryable(ProviderHTTPError(
                f"The connection to the language model at {self.settings.base_url} failed "
                f"({type(exc).__name__}).", status=0)) from exc
        entry["reply"] = text
        return text, model or self.settings.model

    def _read_stream(self, resp: httpx.Response, entry: dict[str, Any],
                     progress: Progress | None, deadline: float) -> tuple[str, str]:
        pieces: list[str] = []
        raw: list[str] = []
        model = ""
        received = 0
        done = False
        for line in resp.iter_lines():
            raw.append(line)
            if time.monotonic() > deadline:
                raise httpx.ReadTimeout("the stream ran past the timeout")
            if not line.startswith("data:"):
                continue  # comments (": keep-alive"), event names, blank separators
            data = line[len("data:"):].strip()
            if data == "[DONE]":
                done = True
                break
            try:
                chunk = json.loads(data)
            except json.JSONDecodeError as exc:
                entry["response"] = "\n".join(raw)[:4000]
                raise _Retryable(ProviderProtocolError(
                    "The language model sent a streamed chunk that is not JSON; check that the "
                    "endpoint speaks the OpenAI chat-completions protocol.")) from exc
            if isinstance(chunk, dict) and "error" in chunk:
                entry["response"] = "\n".join(raw)[:4000]
                raise _Retryable(ProviderHTTPError(
                    f"The language model reported an error mid-stream: {_error_text(chunk)}",
                    status=200))
            model = model or str(chunk.get("model") or "")
            delta = _delta_text(chunk)
            if delta:
                pieces.append(delta)
                received += len(delta)
                if progress is not None:
                    progress(received)
            if _finished(chunk):
                done = True
        entry["response"] = "\n".join(raw)[-4000:]
        if not done:
            raise _Retryable(ProviderProtocolError(
                "The language model's streamed reply stopped before it was complete."))
        return "".join(pieces), model

    def _status_error(self, resp: httpx.Response) -> Exception:
        status = resp.status_code
        detail = _error_text(_safe_json(resp.text)) or resp.text[:200].strip()
        if status == 429:
            return _Retryable(ProviderRateLimited(
                f"The language model at {self.settings.base_url} is rate-limiting us (429); "
                "wait a minute or raise the account's limits."), _retry_after(resp))
        if status in RETRY_STATUSES:
            return _Retryable(ProviderHTTPError(
                f"The language model at {self.settings.base_url} failed with {status}: {detail}",
                status=status), _retry_after(resp))
        if status in (401, 403):
            return ProviderHTTPError(
                f"The language model at {self.settings.base_url} refused the API key ({status}); "
                "set INTERPRET_LLM_API_KEY to a valid key.", status=status)
        if status == 404:
            return ProviderHTTPError(
                f"{self.url()} was not found (404): check INTERPRET_LLM_BASE_URL (it usually ends "
                f"in /v1) and INTERPRET_LLM_MODEL ({self.settings.model!r}). {detail}",
                status=status)
        return ProviderHTTPError(
            f"The language model at {self.settings.base_url} refused the request ({status}): "
            f"{detail}", status=status)


class _Retryable(Exception):
    """Internal: a failure worth another try, carrying the error to raise if none is left."""

    def __init__(self, error: ProviderError, retry_after: float | None = None) -> None:
        super().__init__(str(error))
        self.error = error
        self.retry_after = retry_after


def _retry_after(resp: httpx.Response) -> float | None:
    value = resp.headers.get("retry-after")
    if not value:
        return None
    try:
        return float(value)
    except ValueError:
        pass
    try:
        return max(parsedate_to_datetime(value).timestamp() - time.time(), 0.0)
    except (TypeError, ValueError):
        return None


def _safe_json(text: str) -> Any:
    try:
        return json.loads(text)
    except (json.JSONDecodeError, ValueError):
        return None


def _error_text(payload: Any) -> str:
    if isinstance(payload, dict):
        error = payload.get("error")
        if isinstance(error, dict):
            return str(error.get("message") or error)
        if error:
            return str(error)
    return ""


def _parse_completion(text: str) -> tuple[str, str]:
    """(content, model) of a non-streamed chat completion."""
    payload = _safe_json(text)
    try:
        content = payload["choices"][0]["message"]["content"]
    except (TypeError, KeyError, IndexError) as exc:
        raise _Retryable(ProviderProtocolError(
            "The language model's reply is not a chat completion (no choices[0].message."
            "content); check that the endpoint speaks the OpenAI chat-completions protocol.")
        ) from exc
    if not isinstance(content, str):
        raise _Retryable(ProviderProtocolError("The language model's reply has no text content."))
    return content, str(payload.get("model") or "")


def _delta_text(chunk: Any) -> str:
    try:
        choice = chunk["choices"][0]
    except (TypeError, KeyError, IndexError):
        return ""
    delta = choice.get("delta") or {}
    content = delta.get("content")
    return content if isinstance(content, str) else ""


def _finished(chunk: Any) -> bool:
    try:
        return chunk["choices"][0].get("finish_reason") is not None
    except (TypeError, KeyError, IndexError, AttributeError):
        return False
