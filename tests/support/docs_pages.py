"""The API docs pages of a running app, checked over HTTP: every URL a page references is the
app's own (a path, never another host), and each answers 200 with the content type its kind of
file needs (a browser refuses a script served as text/plain, and the page stays blank)."""

from __future__ import annotations

import re
from html.parser import HTMLParser

import httpx

#: The content type each kind of referenced file must be served with.
CONTENT_TYPES = {".js": "text/javascript", ".css": "text/css", ".png": "image/png",
                 ".json": "application/json"}


class _References(HTMLParser):
    """The `src`, `href` and `spec-url` attributes of a page, and the `url:` its script sets."""

    def __init__(self) -> None:
        super().__init__()
        self.urls: list[str] = []
        self._in_script = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self._in_script = tag == "script"
        self.urls += [value for name, value in attrs
                      if name in ("src", "href", "spec-url") and value is not None]

    def handle_endtag(self, tag: str) -> None:
        self._in_script = False

    def handle_data(self, data: str) -> None:
        if self._in_script:
            self.urls += re.findall(r"""\burl:\s*['"]([^'"]+)['"]""", data)


def page_references(html: str) -> list[str]:
    parser = _References()
    parser.feed(html)
    return parser.urls


def check_docs_page(base_url: str, page: str, openapi_path: str) -> list[str]:
    """Check the docs page `page` of the app at `base_url`; returns the URLs it references."""
    response = httpx.get(base_url + page)
    assert response.status_code == 200, f"{page} answered {response.status_code}"
    assert response.headers["content-type"].startswith("text/html")
    urls = page_references(response.text)
    assert openapi_path in urls, f"{page} does not load {openapi_path}: {urls}"
    assert any(url.endswith(".js") for url in urls), f"{page} loads no script: {urls}"
    for url in urls:
        # A path of this app: not a scheme (http:, data:), not a protocol-relative //host.
        assert url.startswith("/") and not url.startswith("//"), f"{page} references {url}"
        asset = httpx.get(base_url + url)
        assert asset.status_code == 200, f"{url} answered {asset.status_code}"
        suffix = "." + url.rsplit(".", 1)[-1]
        assert suffix in CONTENT_TYPES, f"{page} references {url}, a kind of file not expected"
        expected = CONTENT_TYPES[suffix]
        assert asset.headers["content-type"].startswith(expected), \
            f"{url} is served as {asset.headers['content-type']}, not {expected}"
        assert asset.content, f"{url} is empty"
    return urls
