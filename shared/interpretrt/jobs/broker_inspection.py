"""Which jobs have a message in Redis: waiting in a queue or delivered and not yet acknowledged.

The reconciler asks this before re-sending a job that looks forgotten. It reads kombu's Redis
layout directly (a list per queue, `unacked` for delivered messages), under the job system's key
prefix; it never changes anything.
"""

from __future__ import annotations

import json
from collections.abc import Iterable

import redis

from interpretrt.jobs import queues

#: kombu's separator between a queue name and its priority step (`train\x06\x163`).
PRIORITY_SEPARATOR = "\x06\x16"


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


def jobs_in_broker(client: redis.Redis, prefix: str,
                   queue_names: Iterable[str] = queues.QUEUES) -> set[str]:
    """Job ids with a message waiting in one of the queues or held unacknowledged by a worker."""
    found: set[str] = set()
    for key in _queue_keys(client, prefix, queue_names):
        for raw in client.lrange(key, 0, -1):
            job_id = _job_id_of(raw)
            if job_id is not None:
                found.add(job_id)
    for raw in client.hvals(f"{prefix}unacked"):
        job_id = _job_id_of(raw)
        if job_id is not None:
            found.add(job_id)
    return found
