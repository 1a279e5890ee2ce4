"""Fixtures of the store's tests: per test module, a fresh database of each backend (SQLite and
PostgreSQL) and a real store process serving it, plus a client holding the token."""

from __future__ import annotations

import secrets
from collections.abc import Iterator
from pathlib import Path

import pytest

from interpretrt.store_api.client import StoreClient
from tests.store.databases import BACKENDS, fresh_database, postgres_reachable
from tests.store.servers import StoreServer

_BACKEND_PARAMS = [pytest.param(name, marks=[pytest.mark.postgres] if name == "postgres" else [])
                   for name in BACKENDS]


@pytest.fixture(scope="module", params=_BACKEND_PARAMS)
def backend(request: pytest.FixtureRequest) -> str:
    if request.param == "postgres":
        why = postgres_reachable()
        if why:
            pytest.skip(why)
    return str(request.param)


@pytest.fixture(scope="module")
def database_url(backend: str, tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    with fresh_database(backend, tmp_path_factory.mktemp(f"store-{backend}")) as url:
        yield url


@pytest.fixture(scope="module")
def token() -> str:
    return secrets.token_urlsafe(24)


@pytest.fixture(scope="module")
def server(database_url: str, token: str,
           tmp_path_factory: pytest.TempPathFactory) -> Iterator[StoreServer]:
    log = Path(tmp_path_factory.mktemp("store-log")) / "store.log"
    store = StoreServer(database_url, token, log)
    yield store
    store.stop()


@pytest.fixture(scope="module")
def client(server: StoreServer, token: str) -> Iterator[StoreClient]:
    with StoreClient(server.url, token) as store_client:
        yield store_client
