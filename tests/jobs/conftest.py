"""Fixtures of the job-system tests: one private Redis + store per module, workers on demand.

The store runs on SQLite; `INTERPRET_TEST_JOBS_BACKEND=postgres` runs it on a fresh database of
the PostgreSQL test server instead (`tests.store.databases`)."""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import ExitStack
from pathlib import Path

import pytest

from interpretrt.jobs.context import JobContext
from interpretrt.jobs.store_client import JobStoreClient
from tests.jobs.system_under_test import System, make_system
from tests.store.databases import fresh_database, postgres_reachable


@pytest.fixture(scope="module")
def system(tmp_path_factory: pytest.TempPathFactory) -> Iterator[System]:
    tmp = Path(tmp_path_factory.mktemp("jobs"))
    with ExitStack() as stack:
        sut = make_system(tmp)
        if os.environ.get("INTERPRET_TEST_JOBS_BACKEND") == "postgres":
            why = postgres_reachable()
            if why:
                pytest.skip(why)
            sut.database_url = stack.enter_context(fresh_database("postgres", tmp))
        try:
            sut.start_redis()
            sut.start_store()
            yield sut
        finally:
            sut.stop()


@pytest.fixture(scope="module")
def context(system: System) -> Iterator[JobContext]:
    ctx = JobContext.create(system.jobs_settings(),
                            store=JobStoreClient(system.store_url, "dev-store-token"))
    yield ctx
    ctx.close()
