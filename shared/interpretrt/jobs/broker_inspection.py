"""Which jobs have a message in Redis: waiting in a queue, or delivered and not yet acknowledged.

The reconciler asks this before re-sending a job that looks forgotten. It reads kombu's Redis
layout directly (a list per queue; `unacked`, a hash of delivered messages, and `unacked_index`,
their delivery times), under the job system's key prefix; it never changes anything.

A delivered message stays in `unacked` until its task ran (`acks_late`), or until Redis' 2-hour
visibility timeout hands it out again if its worker died. A worker claims its job within
milliseconds of the delivery, so a message delivered long ago whose job is still `queued` in the
store belongs to a worker that died between receiving and claiming: `BrokerView.holds` stops
counting it after the grace it is given.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import cast

import redis

from interpretrt.jobs import queues

#: kombu's separator between a queue name and its priority step (`train\x06\x163`).
PRIORITY_SEPARATOR = "\x06\x16"


@dataclass(frozen=True)
class BrokerView:
    """What Redis holds for the job system, read at one moment."""

    #: Jobs with a message waiting in a queue.
    waiting: frozenset[str] = frozenset()
    #: Jobs with a delivered, unacknowledged message -> the newest delivery (Unix seconds).
    delivered: dict[str, float] = field(default_factory=dict)

    @property
    def jobs(self) -> set[str]:
        return set(self.waiting) | set(self.delivered)

    def holds(self, job_id: str, now: float, delivered_grace_s: float) -> bool:
        """Whether a message of the job is still on its way: waiting, or delivered less than
        `delivered_grace_s` ago (after that, to a worker that did not claim it)."""
        if job_id in self.waiting:
            return True
        delivered_at = self.delivered.get(job_id)
        return delivered_at is not None and now - delivered_at < delivered_grace_s


def _job_id_of(raw: bytes | str) -> str | None:
    try:
        message = json.loads(raw)
    except ValueError:
        return None
    if isinstance(message, list):  # unacked entries are [message, exchange, routing_key]
        message = message[0] if message else {}
    if not isinstance(message, dict):
        return None
    job_id = (message.get("headers") or {}).get(queues.JOB_HEADER)
    return str(job_id) if job_id is not None else None


def _queue_keys(client: redis.Redis, prefix: str, names: Iterable[str]) -> list[bytes]:
    keys: list[bytes] = []
    for name in names:
        keys.append(f"{prefix}{name}".encode())
        keys.extend(client.scan_iter(match=f"{prefix}{name}{PRIORITY_SEPARATOR}*".encode()))
    return keys


def inspect_broker(client: redis.Redis, prefix: str,
                   queue_names: Iterable[str] = queues.QUEUES) -> BrokerView:
    """The jobs waiting in the queues and the jobs delivered but not acknowledged."""
    waiting: set[str] = set()
    for key in _queue_keys(client, prefix, queue_names):
        for raw in client.lrange(key, 0, -1):
            job_id = _job_id_of(raw)
            if job_id is not None:
                waiting.add(job_id)
    delivered: dict[str, float] = {}
    # redis-py types the replies of its sync and async clients as one union: this is the sync one.
    scored = cast("list[tuple[bytes | str, float]]",
                  client.zrange(f"{prefix}unacked_index", 0, -1, withscores=True))
    when = {tag: float(score) for tag, score in scored}
    for tag, raw in client.hgetall(f"{prefix}unacked").items():
        job_id = _job_id_of(raw)
        if job_id is None:
            continue
        # No index entry (kombu writes both in one transaction): treat it as delivered now.
        delivered_at = when.get(tag, float("inf"))
        delivered[job_id] = max(delivered.get(job_id, 0.0), delivered_at)
    return BrokerView(frozenset(waiting), delivered)


def jobs_in_broker(client: redis.Redis, prefix: str,
                   queue_names: Iterable[str] = queues.QUEUES) -> set[str]:
    """Job ids with a message waiting in one of the queues or held unacknowledged by a worker."""
    return inspect_broker(client, prefix, queue_names).jobs
