"""`JobContext`: the store client, the Celery app, the settings and the progress publisher that
dispatch, the stage tasks and the reconciler share.

Workers build one per process, after the pool forked (`worker_context()`), since neither an
httpx client nor a Redis connection may cross a fork; the threads of a threads-pool worker share
it (an httpx client and a redis-py client, a connection pool, are both safe across threads). A
worker's store client retries the calls that are safe to repeat while the store does not answer
(`store_retry`); other callers (the gateway, the reconciler, the CLI) get their answer, or the
store's absence, at once.
"""

from __future__ import annotations

import os
import threading
from dataclasses import dataclass

import redis
from celery import Celery

from interpretrt.jobs.events import ProgressPublisher
from interpretrt.jobs.settings import JobsSettings
from interpretrt.jobs.store_client import JobStoreClient
from interpretrt.store_api.client import StoreClient


@dataclass
class JobContext:
    """Everything a job-system call needs to reach the store and the broker."""

    settings: JobsSettings
    store: StoreClient
    celery: Celery
    publisher: ProgressPublisher
    redis: redis.Redis

    @classmethod
    def create(cls, settings: JobsSettings | None = None, celery: Celery | None = None,
               store: StoreClient | None = None) -> JobContext:
        from interpretrt.jobs.app import make_celery

        settings = settings or JobsSettings()
        client = redis.Redis.from_url(settings.redis_url, socket_timeout=10,
                                      socket_connect_timeout=5)
        return cls(settings=settings,
                   store=store or JobStoreClient.from_settings(),
                   celery=celery or make_celery(settings),
                   publisher=ProgressPublisher(client, settings.key_prefix),
                   redis=client)

    def close(self) -> None:
        self.store.close()
        self.redis.close()


_worker_contexts: dict[int, JobContext] = {}
#: The first tasks of a threads-pool worker start together: one of them builds the context.
_worker_contexts_lock = threading.Lock()


def worker_context(celery: Celery) -> JobContext:
    """This process's context for tasks of `celery` (built on first use after a fork, once
    however many threads ask at the same moment)."""
    pid = os.getpid()
    context = _worker_contexts.get(pid)
    if context is not None:
        return context
    with _worker_contexts_lock:
        context = _worker_contexts.get(pid)
        if context is not None:
            return context
        settings = getattr(celery.conf, "interpret_settings", None) or JobsSettings()
        context = JobContext.create(settings, celery=celery,
                                    store=JobStoreClient.for_worker(settings))
        _worker_contexts.clear()  # contexts inherited from a parent process are unusable here
        _worker_contexts[pid] = context
    return context
