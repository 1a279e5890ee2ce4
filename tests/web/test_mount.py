"""`mount_web(app)` without a browser: every page is served as HTML, and every script, style
and module import the pages reference exists in the package (a missing file would only show up
as a blank page in a browser)."""

from __future__ import annotations

import re
from pathlib import Path

from fastapi import FastAPI
from fastapi.testclient import TestClient

from interpretrt.gateway.web import PAGES, mount_web
from interpretrt.gateway.web.mount import PAGES_DIR, STATIC_DIR


def _client() -> TestClient:
    return TestClient(mount_web(FastAPI()))


def test_every_page_is_served_as_html_without_caching() -> None:
    client = _client()
    for path, filename in PAGES.items():
        response = client.get(path)
        assert response.status_code == 200, path
        assert response.headers["content-type"].startswith("text/html")
        assert response.headers["cache-control"] == "no-cache"
        assert response.text == (PAGES_DIR / filename).read_text()
    assert client.get("/join", follow_redirects=False).headers["location"] == "/"


def test_every_referenced_static_file_exists_and_is_served() -> None:
    client = _client()
    referenced = set()
    for page in PAGES_DIR.glob("*.html"):
        referenced |= set(re.findall(r'(?:src|href)="(/static/[^"]+)"', page.read_text()))
    assert referenced, "the pages reference no static files"
    for url in sorted(referenced):
        response = client.get(url)
        assert response.status_code == 200, url


def test_every_module_import_resolves_to_a_file() -> None:
    modules = list((STATIC_DIR / "js").rglob("*.js"))
    for module in modules:
        for target in re.findall(r'from "(\.{1,2}/[^"]+)"', module.read_text()):
            resolved = (module.parent / target).resolve()
            assert resolved.is_file(), f"{module.name} imports {target}, which does not exist"
            assert Path(STATIC_DIR.resolve()) in resolved.parents


def test_unknown_static_file_is_a_404() -> None:
    assert _client().get("/static/js/no-such-module.js").status_code == 404
