"""The API docs pages in a real headless Chromium with every other host out of reach (issue #14).

Each request the page makes to a host other than 127.0.0.1 is aborted and recorded, as in a lab
without internet: Swagger UI must still list the operations, and its Authorize dialog (the
gateway's two security schemes) must put a participant's token on a "Try it out" request; ReDoc
must still render the operations. No page may even try another host.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any
from urllib.parse import urlsplit

import httpx
import pytest

from tests.web import teaching
from tests.web.conftest import skip_reason
from tests.web.system import WebSystem

_REASON = skip_reason()
pytestmark = [pytest.mark.slow, pytest.mark.skipif(_REASON is not None, reason=_REASON or "")]

TIMEOUT_MS = 30_000


class OfflinePage:
    """A page whose requests to any host but 127.0.0.1 are aborted; `blocked` lists them."""

    def __init__(self, browser: Any) -> None:
        self.context = browser.new_context()
        self.blocked: list[str] = []
        self.context.route("**/*", self._only_loopback)
        self.page = self.context.new_page()

    def _only_loopback(self, route: Any) -> None:
        url = route.request.url
        if urlsplit(url).hostname == "127.0.0.1" or url.startswith(("data:", "blob:")):
            route.continue_()
        else:
            self.blocked.append(url)
            route.abort()


@pytest.fixture
def offline(browser: Any) -> Iterator[OfflinePage]:
    page = OfflinePage(browser)
    try:
        yield page
    finally:
        page.context.close()


def _operation_count(openapi: dict[str, Any]) -> int:
    methods = {"get", "put", "post", "delete", "patch"}
    return sum(1 for item in openapi["paths"].values() for method in item if method in methods)


def _check_swagger_ui(offline: OfflinePage, base_url: str, docs: str, openapi_path: str) -> Any:
    openapi = httpx.get(base_url + openapi_path).json()
    page = offline.page
    page.goto(base_url + docs)
    operations = page.locator(".opblock")
    operations.first.wait_for(state="visible", timeout=TIMEOUT_MS)
    assert operations.count() == _operation_count(openapi)
    first_path = next(iter(openapi["paths"]))
    assert page.locator(f'.opblock-summary-path[data-path="{first_path}"]').count() >= 1
    return page


def test_the_gateways_swagger_ui_works_offline_and_its_authorize_sends_the_token(
        web_system: WebSystem, offline: OfflinePage) -> None:
    code = teaching.enrol(web_system, teaching.new_study(web_system, teaching.unique("docs")),
                          "docs reader", "interpret")
    token = httpx.post(f"{teaching.api(web_system)}/join", json={"join_code": code}).json()["token"]
    page = _check_swagger_ui(offline, web_system.url, "/api/v1/docs", "/api/v1/openapi.json")
    page.get_by_role("button", name="Authorize").first.click()
    dialog = page.locator(".modal-ux")
    dialog.wait_for(state="visible", timeout=TIMEOUT_MS)
    # The two schemes the gateway declares: the participant's bearer token, the experimenter key.
    bearer = dialog.locator(".auth-container").filter(has_text="bearer")
    assert dialog.locator(".auth-container").filter(has_text="experimenterKey").count() == 1
    bearer.get_by_role("textbox").fill(token)
    bearer.get_by_role("button", name="Apply credentials").click()
    bearer.get_by_role("button", name="Remove authorization").wait_for(state="visible",
                                                                       timeout=TIMEOUT_MS)
    bearer.get_by_role("button", name="Close").click()
    # "Try it out" on GET /api/v1/me: Swagger UI sends the token, the gateway knows who it is.
    me = page.locator("#operations-participant-me_api_v1_me_get")
    me.locator(".opblock-summary").click()
    me.get_by_role("button", name="Try it out").click()
    me.get_by_role("button", name="Execute").click()
    status = me.locator(".live-responses-table tr.response .response-col_status").first
    status.wait_for(state="visible", timeout=TIMEOUT_MS)
    assert status.inner_text().strip().startswith("200"), status.inner_text()
    assert offline.blocked == []


def test_the_gateways_redoc_works_offline(web_system: WebSystem, offline: OfflinePage) -> None:
    openapi = httpx.get(web_system.url + "/api/v1/openapi.json").json()
    first = next(iter(openapi["paths"].values()))
    summary = next(iter(first.values()))["summary"]
    page = offline.page
    page.goto(web_system.url + "/api/v1/redoc")
    page.get_by_role("heading", name=summary).first.wait_for(state="visible", timeout=TIMEOUT_MS)
    assert offline.blocked == []


def test_the_stores_swagger_ui_works_offline(web_system: WebSystem,
                                             offline: OfflinePage) -> None:
    store_url = f"http://127.0.0.1:{web_system.stack.settings.store_port}"
    _check_swagger_ui(offline, store_url, "/docs", "/openapi.json")
    assert offline.blocked == []
