"""`python -m interpretrt.jobs.healthcheck`: exit 0 when this container reaches Redis and the store.

A worker container's healthcheck. A Celery worker in the solo pool cannot answer a broker ping
while it runs a job, so asking the worker itself would mark every busy worker unhealthy; what a
worker needs to make progress is its broker and its store, and this checks exactly those. The
same holds for a threads-pool worker (the restructure queue's), whatever number of jobs it runs.
"""

from __future__ import annotations

import sys

import httpx
import redis

from interpretrt.jobs.settings import JobsSettings
from interpretrt.store_api.client import StoreClientSettings


def main() -> int:
    settings = JobsSettings()
    try:
        redis.Redis.from_url(settings.redis_url, socket_connect_timeout=3,
                             socket_timeout=3).ping()
    except (redis.RedisError, OSError) as exc:
        print(f"unhealthy: Redis at {settings.redis_url} does not answer: {exc}")
        return 1
    store_url = StoreClientSettings().url
    try:
        httpx.get(f"{store_url.rstrip('/')}/health", timeout=3).raise_for_status()
    except httpx.HTTPError as exc:
        print(f"unhealthy: the store at {store_url} does not answer: {exc}")
        return 1
    print("healthy")
    return 0


if __name__ == "__main__":
    sys.exit(main())
