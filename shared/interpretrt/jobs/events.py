"""Progress events: a Redis pub/sub channel per job, next to the store row that polling reads.

An event is one `event_stream.ProgressEvent` as JSON (`job_id`, `state`, `stage`, `fraction`,
`message`, and `batch`, `batches`, `loss` while training). The gateway subscribes to
`job_channel(prefix, job_id)` to stream a job; a client that missed events reads the store's
job row, which always holds the latest fraction, stage and message. Publishing is best effort:
a Redis hiccup must not fail the job whose progress it reports.
"""

from __future__ import annotations

import logging

import redis

from interpretrt.jobs.event_stream import ProgressEvent

log = logging.getLogger(__name__)


def job_channel(prefix: str, job_id: str) -> str:
    """The pub/sub channel of one job's progress events."""
    return f"{prefix}job:{job_id}"


class ProgressPublisher:
    """Publishes progress events of jobs on their channels."""

    def __init__(self, client: redis.Redis, prefix: str) -> None:
        self._client = client
        self._prefix = prefix

    @classmethod
    def from_url(cls, url: str, prefix: str) -> ProgressPublisher:
        return cls(redis.Redis.from_url(url, socket_timeout=5, socket_connect_timeout=5), prefix)

    def publish(self, event: ProgressEvent) -> None:
        """Send one event to its job's subscribers (dropped, with a log line, if Redis fails)."""
        try:
            self._client.publish(job_channel(self._prefix, event.job_id), event.to_json())
        except redis.RedisError as exc:
            log.warning("progress event for job %s not published: %s", event.job_id, exc)

    def close(self) -> None:
        self._client.close()
