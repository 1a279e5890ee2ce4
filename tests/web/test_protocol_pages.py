"""The study protocol in the participant's pages, in a real headless Chromium against the real
system (the launcher's store, simulator and workers, and the gateway serving the pages).

A study with the paper's protocol and a small practice gate (one pass in a row, 5 % of a lap at any
speed) so a scripted keyboard can pass it. One participant walks the whole protocol: consent, the
background survey (a refused answer shown at its question, then fixed), practice counted by the
server, teaching (the Stop dialog's three choices, a drive paused by a hidden tab, a drive cut off
and the notice about it on the next page), the submission of a chosen trial, the read-only pages,
the questionnaire, the debrief and the closing page; a reload at each stage lands on that stage's
page. Two more participants decline the consent form, and withdraw later. Each stage's page is
screenshotted into artifacts/screenshots/protocol-*.png.
"""

from __future__ import annotations

import re
import time
import uuid
from pathlib import Path
from typing import Any

import httpx
import pytest

from tests.support.factories import demonstration
from tests.web.axe import assert_accessible
from tests.web.conftest import skip_reason
from tests.web.system import EXPERIMENTER_KEY, WebSystem
from tests.web.teaching import wait_job

_REASON = skip_reason()
pytestmark = [pytest.mark.slow, pytest.mark.skipif(_REASON is not None, reason=_REASON or "")]

LAPTOP = {"width": 1280, "height": 800}
BOSS = {"Authorization": f"Bearer {EXPERIMENTER_KEY}"}
#: A gate a keyboard passes in a few seconds; the rest of the protocol is the paper's.
PROTOCOL = {"practice": {"passes_in_row": 1, "pass_progress": 0.05, "pass_speed": 0},
            "min_demonstration_steps": 50, "evaluation_profile": "quick"}

# Stands in for a hidden tab: headless Chromium never hides one, so the test sets
# `document.hidden` and sends the event the page listens to.
HIDDEN_TAB = """
window.__hidden = false;
Object.defineProperty(document, 'hidden', {configurable: true, get: () => window.__hidden});
window.__setHidden = (hidden) => {
  window.__hidden = hidden;
  document.dispatchEvent(new Event('visibilitychange'));
};
"""


@pytest.fixture(scope="module")
def study(web_system: WebSystem) -> dict[str, Any]:
    api = web_system.url + "/api/v1"
    made = httpx.post(f"{api}/studies", headers=BOSS, json={
        "name": f"protocol-{uuid.uuid4().hex[:6]}", "min_tests": 1, "protocol": PROTOCOL})
    made.raise_for_status()
    codes = {}
    for label in ("T01", "D01", "W01"):
        enrolled = httpx.post(f"{api}/studies/{made.json()['id']}/participants", headers=BOSS,
                              json={"label": label, "condition": "interpret"})
        enrolled.raise_for_status()
        codes[label] = enrolled.json()
    return {"api": api, "id": made.json()["id"], "participants": codes}


def _context(browser: Any, system: WebSystem) -> Any:
    context = browser.new_context(viewport=LAPTOP, base_url=system.url)
    context.add_init_script(HIDDEN_TAB)
    context.set_default_timeout(60_000)  # the machine may be busy with other work
    return context


def _page(context: Any) -> Any:
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.js_errors = errors
    return page


def _check(page: Any) -> None:
    """No sideways overflow, every visible control named, no script error, and no serious or
    critical axe-core violation."""
    overflow = page.evaluate("document.scrollingElement.scrollWidth - window.innerWidth")
    assert overflow <= 1, f"{page.url} is {overflow}px wider than the window"
    unnamed = page.evaluate("""() => [...document.querySelectorAll(
        'button, a[href], input, select, textarea, canvas[tabindex]')]
      .filter((e) => e.offsetParent !== null || e.type === 'radio')
      .filter((e) => {
        const label = e.labels && e.labels.length ? e.labels[0].textContent : '';
        const name = (e.getAttribute('aria-label') || e.getAttribute('title') || label ||
          e.textContent || '').trim();
        return !name;
      }).map((e) => e.outerHTML.slice(0, 120))""")
    assert not unnamed, f"controls without a name on {page.url}: {unnamed}"
    assert not page.js_errors, f"script errors on {page.url}: {page.js_errors}"
    assert_accessible(page)  # axe-core: no serious or critical violation


def _shot(page: Any, folder: Path, name: str) -> None:
    page.screenshot(path=str(folder / f"protocol-{name}.png"), full_page=True)


def _lands_on(page: Any, path: str) -> None:
    """The page is `path` after a reload too (the stage decides, not the last URL)."""
    page.wait_for_url(f"**{path}")
    page.reload()
    page.wait_for_load_state("networkidle")
    assert page.url.endswith(path), f"a reload at {path} went to {page.url}"


def _join(page: Any, code: str) -> None:
    page.goto("/")
    page.get_by_label("Your join code").fill(code)
    page.get_by_role("button", name="Join").click()


def _code(study: dict[str, Any], label: str) -> str:
    return str(study["participants"][label]["join_code"])


def _token(page: Any) -> dict[str, str]:
    joined = page.evaluate("JSON.parse(localStorage.getItem('interpret.participant'))")
    return {"Authorization": f"Bearer {joined['token']}"}


def _train(api: str, me: dict[str, str]) -> str:
    job = httpx.post(f"{api}/train-and-test", headers=me, json={})
    job.raise_for_status()
    return job.json()["id"]



def _drive(page: Any, seconds: float) -> None:
    """Start a drive from the standard start, hold the gas for `seconds`, then press Stop."""
    page.locator("#go").click()
    page.get_by_text("Drive! Gas").wait_for(timeout=90_000)
    page.keyboard.down("ArrowUp")
    page.wait_for_timeout(int(seconds * 1000))
    page.keyboard.up("ArrowUp")
    page.keyboard.press("Enter")
    page.locator('dialog[data-dialog="drive-choice"]').wait_for()


def test_a_participant_walks_the_whole_protocol(browser: Any, web_system: WebSystem,
                                               study: dict[str, Any], screenshots: Path) -> None:
    api = study["api"]
    context = _context(browser, web_system)
    try:
        page = _page(context)
        _walk_to_teaching(page, _code(study, "T01"), screenshots)
        me = _token(page)
        # A first trial trains through the API while the page drives (one job at a time).
        httpx.post(f"{api}/demonstrations", content=demonstration(80, seed=80).to_npz(), headers={
            **me, "Content-Type": "application/octet-stream"}).raise_for_status()
        first = _train(api, me)
        _stop_dialog_and_pause(page, api, me, screenshots)
        page = _interrupted_drive(context, page, api, me, screenshots)
        wait_job(api, me, first)
        wait_job(api, me, _train(api, me))
        _submit_a_chosen_trial(context, page, api, me, screenshots)
        _questionnaire_debrief_done(page, screenshots)
    finally:
        context.close()


def _walk_to_teaching(page: Any, code: str, screenshots: Path) -> None:
    _join(page, code)
    _lands_on(page, "/consent")
    assert "research study" in page.locator("#consent-text").inner_text()
    assert page.locator('.steps [aria-current="step"]').inner_text().endswith("Consent")
    _check(page)
    _shot(page, screenshots, "1-consent")
    page.get_by_role("button", name="I agree").click()

    _lands_on(page, "/background")
    page.get_by_label("How old are you?").fill("12")
    page.locator("#q-gender-0").check()
    page.locator("#q-ai_experience-1").check()
    page.locator("#q-driving_games-2").check()
    page.get_by_role("button", name="Send my answers").click()
    error = page.locator('[data-question="age"] .field-error')
    error.wait_for()
    assert "18 to 120" in error.inner_text(), error.inner_text()
    assert page.evaluate("document.activeElement.id") == "q-age"
    assert page.get_by_label("How old are you?").get_attribute("aria-invalid") == "true"
    _check(page)
    _shot(page, screenshots, "2-background-refused")
    page.get_by_label("How old are you?").fill("34")
    page.get_by_role("button", name="Send my answers").click()

    # Practice: the server counts the attempt from the drive's own recording.
    _lands_on(page, "/practice")
    assert page.locator("#tally-line").inner_text() == "Pass 0 of 1 in a row, attempt 0 of 20."
    assert "cover 5% of the lap" in page.locator("#rule").inner_text()
    _check(page)
    page.get_by_role("button", name="Start an attempt").click()
    page.get_by_text("Go! Cover 5% of the lap.").wait_for(timeout=90_000)
    page.keyboard.down("ArrowUp")
    page.get_by_text(re.compile(r"^Passed! \d+% of the lap")).wait_for(timeout=60_000)
    page.keyboard.up("ArrowUp")
    assert page.locator("#tally-line").inner_text() == "Pass 1 of 1 in a row, attempt 1 of 20."
    start = page.get_by_role("link", name="Start teaching")
    start.wait_for()
    page.wait_for_function("document.activeElement.id === 'start-teaching'")
    assert not page.evaluate("Object.keys(localStorage).filter((k) => k.includes('practice'))"), \
        "the practice tally must not live in the browser"
    _shot(page, screenshots, "3-practice-passed")
    start.click()
    _lands_on(page, "/home")
    page.locator("nav").get_by_role("link", name="Give a demonstration").wait_for()
    page.wait_for_function("document.body.dataset.teaching === 'open'")


def _stop_dialog_and_pause(page: Any, api: str, me: dict[str, str], screenshots: Path) -> None:
    page.goto("/drive")
    page.locator("canvas.map").wait_for()
    # Kept and used; on the way a hidden tab pauses the drive and nothing is sent meanwhile.
    page.locator("#go").click()
    page.get_by_text("Drive! Gas").wait_for(timeout=90_000)
    page.keyboard.down("ArrowUp")
    # Steps, not seconds: a busy machine steps more slowly, and 50 steps is the study's minimum.
    page.wait_for_function("window.interpretDriveView.path.x.length >= 35")
    page.evaluate("window.__setHidden(true)")
    page.locator("#paused").wait_for()
    page.wait_for_timeout(200)  # the action in flight comes back
    before = page.evaluate("window.interpretDriveView.path.x.length")
    page.wait_for_timeout(800)
    assert page.evaluate("window.interpretDriveView.path.x.length") == before, \
        "the drive went on while the tab was hidden"
    assert "Paused" in page.locator("#status").inner_text()
    page.evaluate("window.__setHidden(false)")
    page.get_by_text(re.compile(r"Driving again after a pause")).wait_for()
    page.wait_for_function("window.interpretDriveView.path.x.length >= 75")
    page.keyboard.up("ArrowUp")
    page.keyboard.press("Enter")
    dialog = page.locator('dialog[data-dialog="drive-choice"]')
    dialog.wait_for()
    assert page.evaluate("document.activeElement.textContent") == "Keep and use for training"
    _check(page)
    _shot(page, screenshots, "4-drive-stop-dialog")
    dialog.get_by_role("button", name="Keep and use for training").click()
    page.get_by_text(re.compile(r"demonstration \d+ is used in training")).wait_for()

    # Too short: stored as not used with the server's note; kept as not used.
    page.locator("#go").wait_for()
    _drive(page, 0.3)
    dialog = page.locator('dialog[data-dialog="drive-choice"]')
    note = dialog.locator(".note").inner_text()
    assert re.search(r"only \d+ steps long", note), note
    _shot(page, screenshots, "5-drive-short-note")
    dialog.get_by_role("button", name="Keep but don’t use").click()
    page.get_by_text(re.compile(r"kept, not used in training\. You can move it")).wait_for()

    # Discarded: no longer listed.
    _drive(page, 0.5)
    page.locator('dialog[data-dialog="drive-choice"]').get_by_role("button", name="Discard").click()
    page.get_by_text(re.compile(r"Demonstration \d+ was discarded")).wait_for()
    _check(page)

    demos = httpx.get(f"{api}/demonstrations", headers=me).json()
    driven = [d for d in demos if d["source"] == "human"]
    assert [d["used"] for d in driven] == [True, False], driven
    assert "only" in driven[1]["note"]
    participant = httpx.get(f"{api}/me", headers=me).json()["participant_id"]
    detail = httpx.get(f"{api}/admin/participants/{participant}/detail", headers=BOSS).json()
    kinds = [event["kind"] for event in detail["events"]]
    assert "drive_paused" in kinds and "drive_resumed" in kinds, kinds
    assert sum(d["discarded"] for d in detail["demonstrations"]) == 1


def _interrupted_drive(context: Any, page: Any, api: str, me: dict[str, str],
                       screenshots: Path) -> Any:
    """A drive whose page goes away before Stop: the next page says what was kept."""
    page.locator("#go").click()
    page.get_by_text("Drive! Gas").wait_for(timeout=90_000)
    page.keyboard.down("ArrowUp")
    page.wait_for_timeout(1500)
    page.close()
    deadline = time.monotonic() + 30
    while not any(d["interrupted"] for d in httpx.get(f"{api}/demonstrations", headers=me).json()):
        assert time.monotonic() < deadline, "the cut-off drive was not stored"
        time.sleep(0.5)
    page = _page(context)
    page.goto("/home")
    notice = page.locator("#interrupted-notice")
    notice.wait_for()
    assert "cut off before you pressed Stop" in notice.inner_text()
    assert "not used in training" in notice.inner_text()
    _check(page)
    _shot(page, screenshots, "6-home-interrupted-notice")
    notice.get_by_role("button", name="OK, got it").click()
    page.reload()
    page.locator('[data-list="demo-used"] li').first.wait_for()
    page.wait_for_load_state("networkidle")
    assert page.locator("#interrupted-notice").count() == 0
    return page


def _submit_a_chosen_trial(context: Any, page: Any, api: str, me: dict[str, str],
                           screenshots: Path) -> None:
    # A second tab on the driving page learns about the submission from this one.
    other = _page(context)
    other.goto("/drive")
    other.locator("canvas.map").wait_for()
    other.wait_for_function("!document.querySelector('#go').disabled")

    page.reload()
    page.wait_for_function("!document.querySelector('#submit').disabled")
    choice = page.get_by_label("Trial to hand in")
    options = choice.locator("option").all_inner_texts()
    assert len(options) == 2 and options[0].startswith("Trial 2,") and "(latest)" in options[0]
    choice.select_option(label=options[1])
    asked: list[str] = []

    def accept(dialog: Any) -> None:
        asked.append(dialog.message)
        dialog.accept()

    page.once("dialog", accept)
    page.get_by_role("button", name="Submit the agent").click()
    page.get_by_text("Submitted. Thank you! You handed in Trial 1, average speed").wait_for()
    assert re.match(r"Hand in Trial 1, average speed \d+\.\d as your final agent\?", asked[0])
    assert "This is final" in asked[0]
    submission = httpx.get(f"{api}/submission", headers=me).json()
    assert submission["trial"] == 1, submission

    # Read-only: every teaching control is off, and a banner says what comes next.
    banner = page.locator("#closed-banner")
    banner.wait_for()
    assert "Teaching is over" in banner.inner_text()
    for name in ("Train and test the agent", "Add", "Submitted"):
        assert page.get_by_role("button", name=name, exact=True).is_disabled(), name
    assert all(b.is_disabled() for b in page.locator(".items button").all())
    assert page.evaluate("document.activeElement.id") == "continue"
    _check(page)
    _shot(page, screenshots, "7-home-read-only")
    other.locator("#closed-banner").wait_for()
    assert other.locator("#go").is_disabled()
    _check(other)
    _shot(other, screenshots, "8-drive-read-only")
    other.close()
    # A teaching request now is refused, and the page would say so the same way.
    refused = httpx.post(f"{api}/instructions", headers=me, json={"text": "go faster"})
    assert refused.status_code == 409 and refused.json()["error"]["code"] == "teaching_closed"
    page.get_by_role("link", name="Continue to the questionnaire").click()


def _questionnaire_debrief_done(page: Any, screenshots: Path) -> None:
    _lands_on(page, "/questionnaire")
    page.goto("/home")  # a teaching page sends the person on to their stage
    _lands_on(page, "/questionnaire")
    for number in range(1, 11):
        page.locator(f"#q-sus_{number}-{number % 5}").check()
    page.locator("#q-perception_seen-2").focus()
    page.keyboard.press("Space")  # a Likert row works with the keyboard
    page.keyboard.press("ArrowRight")
    assert page.locator("#q-perception_seen-3").is_checked()
    page.locator("#q-perception_unseen-4").check()
    page.get_by_label("Is there anything you would like to tell us").fill("The diagram helped.")
    _check(page)
    _shot(page, screenshots, "9-questionnaire")
    page.get_by_role("button", name="Send my answers").click()

    _lands_on(page, "/debrief")
    assert "Thank you for taking part" in page.locator("#debrief-text").inner_text()
    _check(page)
    _shot(page, screenshots, "10-debrief")
    page.get_by_role("button", name="Finish").click()

    _lands_on(page, "/done")
    text = page.locator("main").inner_text()
    assert "You handed in Trial 1, average speed" in text
    assert "Please tell the experimenter that you have finished" in text
    assert "For taking part" in text and "$15.00" in text
    assert page.locator("#withdraw").count() == 0  # nothing to withdraw from any more
    _check(page)
    _shot(page, screenshots, "11-done")


def test_declining_the_consent_form_ends_the_study(browser: Any, web_system: WebSystem,
                                                  study: dict[str, Any],
                                                  screenshots: Path) -> None:
    context = _context(browser, web_system)
    try:
        page = _page(context)
        _join(page, _code(study, "D01"))
        page.wait_for_url("**/consent")
        page.get_by_role("button", name="I do not want to take part").click()
        dialog = page.locator('dialog[data-dialog="decline"]')
        dialog.get_by_role("button", name="Go back to the form").click()
        # The dialog goes on its `close` event, which the browser fires a task after the click.
        dialog.wait_for(state="detached")
        assert page.url.endswith("/consent")
        page.get_by_role("button", name="I do not want to take part").click()
        page.locator('dialog[data-dialog="decline"]').get_by_role(
            "button", name="I do not want to take part").click()
        _lands_on(page, "/withdrawn")
        assert page.get_by_role("heading", name="You chose not to take part").is_visible()
        assert "tell the experimenter" in page.locator("main").inner_text()
        _check(page)
        _shot(page, screenshots, "12-declined")
        _join(page, _code(study, "D01"))  # joining again leads back to the same closing page
        _lands_on(page, "/withdrawn")
    finally:
        context.close()


def test_withdrawing_later_asks_first_then_closes(browser: Any, web_system: WebSystem,
                                                 study: dict[str, Any],
                                                 screenshots: Path) -> None:
    api = study["api"]
    context = _context(browser, web_system)
    try:
        page = _page(context)
        _join(page, _code(study, "W01"))
        page.wait_for_url("**/consent")
        page.get_by_role("button", name="I agree").click()
        _lands_on(page, "/background")
        me = _token(page)
        page.get_by_role("button", name="Withdraw from the study").click()
        dialog = page.locator('dialog[data-dialog="withdraw"]')
        dialog.wait_for()
        assert page.evaluate("document.activeElement.textContent") == "No, stay in the study"
        _check(page)
        _shot(page, screenshots, "13-withdraw-dialog")
        page.keyboard.press("Escape")  # Escape keeps the person in the study
        dialog.wait_for(state="detached")  # removed on the dialog's close event, a moment later
        assert page.url.endswith("/background")
        page.get_by_role("button", name="Withdraw from the study").click()
        page.get_by_label("Why are you leaving? (optional)").fill("no time today")
        dialog.get_by_role("button", name="Yes, withdraw").click()
        _lands_on(page, "/withdrawn")
        assert page.get_by_role("heading", name="You have left the study").is_visible()
        assert "marked as withdrawn" in page.locator("main").inner_text()
        _check(page)
        _shot(page, screenshots, "14-withdrawn")
        assert page.evaluate("localStorage.getItem('interpret.participant')") is None
        assert httpx.get(f"{api}/protocol", headers=me).json()["stage"] == "withdrawn"
        refused = httpx.post(f"{api}/consent", headers=me, json={"agree": True})
        assert refused.status_code == 409, refused.text
        page.goto("/home")  # a page opened later in this browser still says so
        page.wait_for_url("**/withdrawn")
    finally:
        context.close()
