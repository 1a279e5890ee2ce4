"""Fixtures of the job-system tests: one private Redis + store per module, workers on demand."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from interpretrt.jobs.context import JobContext
from interpretrt.store.client import StoreClient
from tests.jobs.system_under_test import System, make_system


@pytest.fixture(scope="module")
def system(tmp_path_factory: pytest.TempPathFactory) -> Iterator[System]:
    sut = make_system(Path(tmp_path_factory.mktemp("jobs")))
    try:
        sut.start_redis()
        sut.start_store()
        yield sut
    finally:
        sut.stop()


@pytest.fixture(scope="module")
def context(system: System) -> Iterator[JobContext]:
    ctx = JobContext.create(system.jobs_settings(),
                            store=StoreClient(system.store_url, "dev-store-token"))
    yield ctx
    ctx.close()
