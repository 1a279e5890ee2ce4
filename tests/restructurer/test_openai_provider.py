"""The `openai` provider against a real loopback HTTP server speaking chat completions."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from pydantic import ValidationError

from interpretrt.restructurer.errors import (
    ProviderHTTPError,
    ProviderProtocolError,
    ProviderRateLimited,
    ProviderTimeout,
)
from interpretrt.restructurer.openai_provider import OpenAIChatProvider
from interpretrt.restructurer.settings import LLMSettings
from interpretrt.settings_check import describe_refusal
from tests.restructurer.chat_server import ChatServer, Reply
from tests.restructurer.conftest import loopback_settings

MESSAGES = [{"role": "system", "content": "be brief"}, {"role": "user", "content": "hi"}]
LONG = "[Code]\n```py\n" + "x = 1\n" * 60 + "```\n"


def test_plain_json_reply(tmp_path: Path) -> None:
    with ChatServer([Reply(text="hello there", stream=False)]) as server:
        provider = OpenAIChatProvider(loopback_settings(server, tmp_path, stream=False,
                                                        temperature=0.2))
        reply = provider.chat(MESSAGES)
    assert reply.text == "hello there" and reply.tries == 1
    sent = server.requests[0]
    assert sent["model"] == "loopback-model" and sent["messages"] == MESSAGES
    assert sent["temperature"] == 0.2 and sent["stream"] is False


def test_streaming_reports_progress_in_characters(tmp_path: Path) -> None:
    seen: list[int] = []
    with ChatServer([Reply(text=LONG, chunk_size=25)]) as server:
        reply = OpenAIChatProvider(loopback_settings(server, tmp_path)).chat(MESSAGES, seen.append)
    assert reply.text == LONG
    assert len(seen) >= len(LONG) // 25 and seen == sorted(seen) and seen[-1] == len(LONG)


def test_audit_keeps_request_and_response(tmp_path: Path) -> None:
    with ChatServer([Reply(status=500), Reply(text="fine")]) as server:
        reply = OpenAIChatProvider(loopback_settings(server, tmp_path)).chat(MESSAGES)
    assert [entry["status"] for entry in reply.audit] == [500, 200]
    assert reply.audit[0]["request"]["messages"] == MESSAGES
    assert "scripted 500" in reply.audit[0]["response"]
    assert reply.audit[1]["reply"] == "fine"


def test_retries_429_honouring_retry_after(tmp_path: Path) -> None:
    script = [Reply(status=429, headers={"Retry-After": "0.4"}), Reply(text="ok")]
    with ChatServer(script) as server:
        reply = OpenAIChatProvider(loopback_settings(server, tmp_path, backoff_s=0.0)).chat(
            MESSAGES)
    assert reply.text == "ok" and reply.tries == 2
    gap = server.request_times[1] - server.request_times[0]
    assert gap >= 0.35, "the second try came before Retry-After had passed"
    assert reply.audit[0]["retry_in_s"] == pytest.approx(0.4)


def test_retries_500s_with_growing_backoff(tmp_path: Path) -> None:
    script = [Reply(status=500), Reply(status=503), Reply(status=502), Reply(text="ok")]
    with ChatServer(script) as server:
        reply = OpenAIChatProvider(loopback_settings(server, tmp_path, backoff_s=0.05,
                                                     backoff_jitter=0.0)).chat(MESSAGES)
    assert reply.tries == 4
    delays = [entry["retry_in_s"] for entry in reply.audit[:3]]
    assert delays == pytest.approx([0.05, 0.1, 0.2])


def test_backoff_is_jittered_within_its_bounds(tmp_path: Path) -> None:
    script = [Reply(status=503), Reply(status=503), Reply(text="ok")]
    drawn: list[tuple[float, float]] = []

    def uniform(low: float, high: float) -> float:
        drawn.append((low, high))
        return high  # the longest wait the jitter allows

    with ChatServer(script) as server:
        reply = OpenAIChatProvider(loopback_settings(server, tmp_path, backoff_s=0.05,
                                                     backoff_jitter=0.2),
                                   uniform=uniform).chat(MESSAGES)
    assert drawn == [pytest.approx((0.8, 1.2))] * 2
    assert [entry["retry_in_s"] for entry in reply.audit[:2]] == pytest.approx([0.06, 0.12])


def test_gives_up_after_the_last_retry(tmp_path: Path) -> None:
    with ChatServer([Reply(status=429)]) as server:
        provider = OpenAIChatProvider(loopback_settings(server, tmp_path, max_retries=2,
                                                        backoff_s=0.01))
        with pytest.raises(ProviderRateLimited, match="429"):
            provider.chat(MESSAGES)
    assert len(server.requests) == 3


def test_client_errors_are_not_retried(tmp_path: Path) -> None:
    with ChatServer([Reply(status=401, text="bad key")]) as server:
        provider = OpenAIChatProvider(loopback_settings(server, tmp_path))
        with pytest.raises(ProviderHTTPError, match="INTERPRET_LLM_API_KEY") as info:
            provider.chat(MESSAGES)
    assert info.value.status == 401 and len(server.requests) == 1


def test_a_slow_reply_times_out_then_retries(tmp_path: Path) -> None:
    with ChatServer([Reply(text="late", delay_s=1.5), Reply(text="quick")]) as server:
        provider = OpenAIChatProvider(loopback_settings(server, tmp_path, timeout_s=0.5,
                                                        backoff_s=0.01))
        reply = provider.chat(MESSAGES)
    assert reply.text == "quick" and "did not answer" in reply.audit[0]["error"]


def test_timeout_on_every_try_raises(tmp_path: Path) -> None:
    with ChatServer([Reply(text="late", delay_s=1.0)]) as server:
        provider = OpenAIChatProvider(loopback_settings(server, tmp_path, timeout_s=0.3,
                                                        max_retries=1, backoff_s=0.01))
        started = time.monotonic()
        with pytest.raises(ProviderTimeout, match="within 0.3 s"):
            provider.chat(MESSAGES)
    assert time.monotonic() - started < 3.0


def test_malformed_json_is_a_protocol_error(tmp_path: Path) -> None:
    with ChatServer([Reply(raw_body="{not json")]) as server:
        provider = OpenAIChatProvider(loopback_settings(server, tmp_path, stream=False,
                                                        max_retries=1, backoff_s=0.01))
        with pytest.raises(ProviderProtocolError, match="chat-completions protocol"):
            provider.chat(MESSAGES)
    assert len(server.requests) == 2


def test_truncated_stream_is_retried(tmp_path: Path) -> None:
    with ChatServer([Reply(text=LONG, truncate=True), Reply(text=LONG)]) as server:
        reply = OpenAIChatProvider(loopback_settings(server, tmp_path, backoff_s=0.01)).chat(
            MESSAGES)
    assert reply.text == LONG and reply.tries == 2
    assert "stopped before it was complete" in reply.audit[0]["error"]


def test_wrong_base_url_says_what_to_fix(tmp_path: Path) -> None:
    with ChatServer() as server:
        settings = loopback_settings(server, tmp_path, base_url=server.base_url[:-3] + "/v2")
        with pytest.raises(ProviderHTTPError, match="INTERPRET_LLM_BASE_URL"):
            OpenAIChatProvider(settings).chat(MESSAGES)


@pytest.mark.parametrize("url", ["localhost:9999", "api.openai.com/v1", "ftp://example.org/v1",
                                 "http://"])
def test_a_base_url_that_is_not_http_is_refused_in_a_sentence(url: str) -> None:
    with pytest.raises(ValidationError) as refused:
        LLMSettings(base_url=url)
    text = describe_refusal(refused.value)
    assert text is not None
    assert "INTERPRET_LLM_BASE_URL: must be an http:// or https:// address" in text
    if "://" not in url:
        assert f"did you mean 'http://{url}'" in text
