"""The participant's view of a store job row, and the SSE comment that keeps a stream open.

The stream's frames themselves are `interpretrt.jobs.event_stream` (`sse_frame`).
"""

from __future__ import annotations

from interpretrt.jobs.event_stream import TERMINAL_STATES as TERMINAL_STATES
from interpretrt.jobs.event_stream import JobView
from interpretrt.store_api import schemas as store


def job_view(job: store.Job) -> JobView:
    return JobView(id=job.id, kind=job.kind, state=job.state, stage=job.stage,
                   progress=job.progress, message=job.message, stage_timings=job.stage_timings,
                   error=job.error, result=job.result, created_at=job.created_at,
                   started_at=job.started_at, finished_at=job.finished_at)


def sse_comment(text: str) -> bytes:
    """A comment line: keeps proxies from closing an idle stream."""
    return f": {text}\n\n".encode()
