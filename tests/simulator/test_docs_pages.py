"""The simulator's API docs (Swagger UI at /docs, ReDoc at /redoc) load only files the simulator
serves itself, as the gateway's and the store's do, so they work without internet (issue #14)."""

from __future__ import annotations

from tests.simulator.conftest import RunningSimulator
from tests.support.docs_pages import check_docs_page


def test_swagger_ui_loads_only_the_simulators_own_files(simulator: RunningSimulator) -> None:
    urls = check_docs_page(simulator.base_url, "/docs", "/openapi.json")
    assert "/docs-assets/swagger-ui-bundle.js" in urls


def test_redoc_loads_only_the_simulators_own_files(simulator: RunningSimulator) -> None:
    urls = check_docs_page(simulator.base_url, "/redoc", "/openapi.json")
    assert "/docs-assets/redoc.standalone.js" in urls
