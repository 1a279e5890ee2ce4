"""Reading a Server-Sent Events stream with httpx, for the tests and the demo driver."""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import httpx


def read_events(client: httpx.Client, path: str,
                timeout_s: float = 180.0) -> Iterator[tuple[str, dict[str, Any]]]:
    """`(event, data)` pairs of the stream at `path`, until the server closes it."""
    with client.stream("GET", path, timeout=httpx.Timeout(10.0, read=timeout_s)) as response:
        response.raise_for_status()
        event, data = "message", []
        for line in response.iter_lines():
            if line == "":
                if data:
                    yield event, json.loads("\n".join(data))
                event, data = "message", []
            elif line.startswith("event:"):
                event = line[6:].strip()
            elif line.startswith("data:"):
                data.append(line[5:].strip())
