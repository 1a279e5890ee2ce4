"""The experimenter page's live view, job queue and exports in a real headless Chromium against
the real system: a study made through the API (one participant who taught, one who never
joined), then the page's table, the queue panel, and the downloads, reached by keyboard."""

from __future__ import annotations

import csv
import io
import json
import uuid
import zipfile
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.support.factories import demonstration
from tests.web.conftest import skip_reason
from tests.web.system import EXPERIMENTER_KEY, WebSystem

_REASON = skip_reason()
pytestmark = [pytest.mark.slow, pytest.mark.skipif(_REASON is not None, reason=_REASON or "")]


@pytest.fixture(scope="module")
def live_study(web_system: WebSystem) -> dict[str, Any]:
    api = web_system.url + "/api/v1"
    boss = {"Authorization": f"Bearer {EXPERIMENTER_KEY}"}
    study = httpx.post(f"{api}/studies", headers=boss,
                       json={"name": f"live-{uuid.uuid4().hex[:6]}"}).json()
    taught = httpx.post(f"{api}/studies/{study['id']}/participants", headers=boss,
                        json={"label": "L01", "condition": "interpret"}).json()
    httpx.post(f"{api}/studies/{study['id']}/participants", headers=boss,
               json={"label": "L02", "condition": "baseline"}).raise_for_status()
    token = httpx.post(f"{api}/join", json={"join_code": taught["join_code"]}).json()["token"]
    me = {"Authorization": f"Bearer {token}"}
    demo = demonstration(40, seed=40)
    httpx.post(f"{api}/demonstrations", headers={**me, "Content-Type": "application/octet-stream"},
               content=demo.to_npz()).raise_for_status()
    httpx.post(f"{api}/instructions", headers=me,
               json={"text": "brake before the corners"}).raise_for_status()
    return {"study": study, "demo": demo}


def _download(page: Any, name: str) -> bytes:
    button = page.get_by_role("button", name=name)
    button.focus()
    with page.expect_download() as download:
        page.keyboard.press("Enter")
    return Path(download.value.path()).read_bytes()


def test_live_table_queue_and_exports(browser: Any, web_system: WebSystem,
                                      live_study: dict[str, Any], screenshots: Path) -> None:
    context = browser.new_context(viewport={"width": 1280, "height": 800}, base_url=web_system.url)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.set_default_timeout(60_000)
    try:
        page.goto("/experimenter")
        page.get_by_role("textbox", name="Experimenter key").fill(EXPERIMENTER_KEY)
        page.get_by_role("button", name="Sign in").click()
        study_id = live_study["study"]["id"]
        page.get_by_role("combobox", name="Study").select_option(str(study_id))
        row = page.locator("#participants tr[data-participant]", has_text="L01")
        row.locator('[data-col="demonstrations"]', has_text="1 / 1 (40 steps)").wait_for()
        assert row.locator('[data-col="instructions"]').inner_text() == "1 / 1"
        assert row.get_attribute("data-stage") == "teaching"
        absent = page.locator("#participants tr[data-participant]", has_text="L02")
        assert "not joined yet" in absent.inner_text()
        assert absent.locator('[data-col="instructions"]').inner_text() == "–"
        assert page.locator("#queue-panel").is_visible()
        assert page.get_by_role("combobox", name="Show").is_visible()
        page.screenshot(path=str(screenshots / "experimenter-live.png"), full_page=True)

        archive = zipfile.ZipFile(io.BytesIO(_download(page, "Export demonstrations (Minari zip)")))
        root = f"interpretrt/study-{study_id}-v0/data"
        meta = json.loads(archive.read(f"{root}/metadata.json"))
        assert (meta["total_episodes"], meta["total_steps"]) == (1, 40)
        assert f"{root}/0/part-0.arrow" in archive.namelist()
        page.get_by_role("combobox", name="Table").select_option("instructions")
        rows = list(csv.DictReader(io.StringIO(_download(page, "Download CSV").decode())))
        assert [r["text"] for r in rows] == ["brake before the corners"]

        overflow = page.evaluate("document.scrollingElement.scrollWidth - window.innerWidth")
        assert overflow <= 1, f"the experimenter page is {overflow}px wider than the window"
        assert not errors, errors
    finally:
        context.close()
