"""The participant's view of a store job row, and the SSE framing of its progress events."""

from __future__ import annotations

import json
from typing import Any

from interpretrt.gateway.schemas import JobView
from interpretrt.store_api import schemas as store

TERMINAL_STATES = ("succeeded", "failed")


def job_view(job: store.Job) -> JobView:
    return JobView(id=job.id, kind=job.kind, state=job.state, stage=job.stage,
                   progress=job.progress, message=job.message, stage_timings=job.stage_timings,
                   error=job.error, result=job.result, created_at=job.created_at,
                   started_at=job.started_at, finished_at=job.finished_at)


def sse_event(event: str, data: dict[str, Any], event_id: int | None = None) -> bytes:
    """One Server-Sent Event; `data` is one line of JSON."""
    lines = []
    if event_id is not None:
        lines.append(f"id: {event_id}")
    lines.append(f"event: {event}")
    lines.append("data: " + json.dumps(data, default=str, separators=(",", ":")))
    return ("\n".join(lines) + "\n\n").encode()


def sse_comment(text: str) -> bytes:
    """A comment line: keeps proxies from closing an idle stream."""
    return f": {text}\n\n".encode()
