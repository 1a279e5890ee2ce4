"""Reading a Server-Sent Events stream with httpx, for the tests and the demo driver."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import httpx
from httpx_sse import connect_sse

from interpretrt.jobs.event_stream import frame_data, parse_frame


def read_events(client: httpx.Client, path: str,
                timeout_s: float = 180.0) -> Iterator[tuple[str, dict[str, Any]]]:
    """`(event, data)` pairs of the stream at `path`, until the server closes it; each frame is
    checked against its model (`parse_frame` raises `MalformedEvent` on one that does not fit)."""
    with connect_sse(client, "GET", path, timeout=httpx.Timeout(10.0, read=timeout_s)) as source:
        source.response.raise_for_status()
        for event in source.iter_sse():
            if event.data:  # a block with only `retry:` or `id:` carries no event
                yield event.event, frame_data(parse_frame(event.event, event.data))
