"""The store's API docs (Swagger UI at /docs, ReDoc at /redoc) load only files the store serves
itself, so they work without internet (issue #14). Like the OpenAPI document, they need no token."""

from __future__ import annotations

import httpx

from tests.store.servers import StoreServer
from tests.support.docs_pages import check_docs_page


def test_swagger_ui_loads_only_the_stores_own_files(server: StoreServer) -> None:
    urls = check_docs_page(server.url, "/docs", "/openapi.json")
    assert "/docs-assets/swagger-ui-bundle.js" in urls


def test_redoc_loads_only_the_stores_own_files(server: StoreServer) -> None:
    urls = check_docs_page(server.url, "/redoc", "/openapi.json")
    assert "/docs-assets/redoc.standalone.js" in urls


def test_the_docs_files_are_not_part_of_the_api(server: StoreServer) -> None:
    paths = httpx.get(server.url + "/openapi.json").json()["paths"]
    assert not [path for path in paths if "docs" in path or "redoc" in path]
    assert httpx.get(server.url + "/docs-assets/no-such-file.js").status_code == 404
