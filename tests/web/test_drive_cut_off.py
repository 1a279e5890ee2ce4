"""What the driving page tells a participant whose drive was cut off, in a real Chromium against
real store, simulator and gateway processes: the gateway SIGKILLed mid-drive (the simulator
stores the drive: the next load names it, with the store's id and steps), and the simulator
SIGKILLed mid-drive (the drive is lost: the next load says it has not arrived, and later that
it was not saved) — never "kept" for a drive that was not."""

from __future__ import annotations

import re
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.gateway.conftest import EXPERIMENTER_KEY
from tests.gateway.crash_system import CrashSystem, wait_for
from tests.web.axe import assert_accessible
from tests.web.conftest import skip_reason

_REASON = skip_reason()
pytestmark = [pytest.mark.slow, pytest.mark.skipif(_REASON is not None, reason=_REASON or "")]

LOST = "The connection to the server was lost before this drive was saved"


@pytest.fixture(scope="module")
def crash(tmp_path_factory: pytest.TempPathFactory) -> Iterator[CrashSystem]:
    system = CrashSystem(tmp_path_factory.mktemp("drive-cut-off"))
    system.start()
    try:
        yield system
    finally:
        system.stop()


def _join_code(crash: CrashSystem) -> str:
    """A participant of a study without a protocol (teaching from the start)."""
    api = crash.system.gateway_url + "/api/v1"
    boss = {"Authorization": f"Bearer {EXPERIMENTER_KEY}"}
    study = httpx.post(f"{api}/studies", headers=boss, json={"name": f"cut-{uuid.uuid4().hex}"})
    assert study.status_code == 201, study.text
    enrolled = httpx.post(f"{api}/studies/{study.json()['id']}/participants", headers=boss,
                          json={"condition": "interpret"})
    assert enrolled.status_code == 201, enrolled.text
    return str(enrolled.json()["join_code"])


def _page(browser: Any, crash: CrashSystem) -> Any:
    context = browser.new_context(viewport={"width": 1280, "height": 800},
                                  base_url=crash.system.gateway_url)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.js_errors = errors
    page.set_default_timeout(60_000)  # the machine may be busy with other work
    return page


def _join(page: Any, code: str) -> int:
    page.goto("/")
    page.get_by_label("Your join code").fill(code)
    page.get_by_role("button", name="Join").click()
    page.wait_for_url(re.compile(r"/(practice|home)$"))  # whichever the study starts with
    return int(page.evaluate("JSON.parse(localStorage.getItem('interpret.participant'))"
                             ".participant_id"))


def _start_driving(page: Any) -> None:
    page.goto("/drive")
    page.locator("canvas.map").wait_for()
    page.get_by_role("button", name="Start driving").click()
    page.get_by_text("Drive! Gas").wait_for(timeout=90_000)
    page.keyboard.down("ArrowUp")
    page.wait_for_timeout(1500)


def _notice(page: Any) -> str:
    page.goto("/drive")
    notice = page.locator("#interrupted-notice")
    notice.wait_for()
    return str(notice.inner_text())


def _check(page: Any, shots: Path, name: str) -> None:
    assert not page.js_errors, f"script errors on {page.url}: {page.js_errors}"
    assert_accessible(page)
    page.screenshot(path=str(shots / f"cut-off-{name}.png"), full_page=True)


def test_a_drive_cut_off_by_a_gateway_crash_is_named_on_the_next_load(
        browser: Any, crash: CrashSystem, screenshots: Path) -> None:
    page = _page(browser, crash)
    pid = _join(page, _join_code(crash))
    _start_driving(page)
    crash.kill_gateway()
    page.get_by_text(LOST).wait_for()
    assert "was kept" not in page.locator("#status").inner_text()
    stored = wait_for("the simulator storing the drive",
                      lambda: crash.store.list_demonstrations(pid))
    assert len(stored) == 1 and stored[0].interrupted

    crash.start_gateway()
    text = _notice(page)
    assert f"cut off before you pressed Stop (demonstration {stored[0].id}, " \
           f"{stored[0].length} steps)" in text, text
    assert "not among your demonstrations" not in text
    _check(page, screenshots, "gateway-crash")
    page.locator("#interrupted-notice").get_by_role("button", name="OK, got it").click()
    page.reload()
    page.locator("canvas.map").wait_for()
    page.wait_for_load_state("networkidle")
    assert page.locator("#interrupted-notice").count() == 0
    page.context.close()


def test_a_drive_lost_with_its_simulator_is_never_said_to_be_kept(
        browser: Any, crash: CrashSystem, screenshots: Path) -> None:
    page = _page(browser, crash)
    pid = _join(page, _join_code(crash))
    _start_driving(page)
    crash.kill_simulator()  # the recording was in that process only
    try:
        page.get_by_text(LOST).wait_for()
    finally:
        crash.simulator_process.start()
    text = _notice(page)
    assert "is not among your demonstrations yet" in text, text
    assert "was kept" not in text
    _check(page, screenshots, "lost-waiting")
    assert crash.store.list_demonstrations(pid) == []

    # Five minutes later (the note's clock moved back), the page says the drive was not saved.
    page.evaluate("""() => {
        const cut = JSON.parse(localStorage.getItem('interpret.cut-off'));
        cut.at -= 10 * 60 * 1000;
        localStorage.setItem('interpret.cut-off', JSON.stringify(cut));
    }""")
    text = _notice(page)
    assert "was not saved" in text and "drive it again" in text, text
    page.locator("#interrupted-notice").get_by_role("button", name="OK, got it").click()
    page.reload()
    page.locator("canvas.map").wait_for()
    page.wait_for_load_state("networkidle")
    assert page.locator("#interrupted-notice").count() == 0
    page.context.close()
