"""The gateway's API docs (Swagger UI at /api/v1/docs, ReDoc at /api/v1/redoc) load only files
the gateway serves itself, so they work in a lab without internet (issue #14)."""

from __future__ import annotations

import httpx

from tests.gateway.conftest import System
from tests.support.docs_pages import check_docs_page

OPENAPI = "/api/v1/openapi.json"


def test_swagger_ui_loads_only_the_gateways_own_files(system: System) -> None:
    urls = check_docs_page(system.gateway_url, "/api/v1/docs", OPENAPI)
    assert "/api/v1/docs-assets/swagger-ui-bundle.js" in urls
    assert "/api/v1/docs-assets/swagger-ui.css" in urls


def test_redoc_loads_only_the_gateways_own_files(system: System) -> None:
    urls = check_docs_page(system.gateway_url, "/api/v1/redoc", OPENAPI)
    assert "/api/v1/docs-assets/redoc.standalone.js" in urls


def test_the_docs_files_are_not_part_of_the_api(system: System) -> None:
    paths = httpx.get(system.gateway_url + OPENAPI).json()["paths"]
    assert not [path for path in paths if "docs" in path or "redoc" in path]
    missing = httpx.get(system.gateway_url + "/api/v1/docs-assets/no-such-file.js")
    assert missing.status_code == 404
