"""The web interface end to end in a real headless Chromium against the real system.

The experimenter creates a study with an InterPReT and a baseline participant; an InterPReT
participant joins, adds an instruction, drives a demonstration with the keyboard, trains and
tests, sees the history entry, reads the strategy and watches the agent; a baseline participant
sees no instruction panel and no strategy; the experimenter sees both. The tests share the
system and the browser only: each one's participants are made by its fixtures (through the REST
API, `tests.web.teaching`), so they pass in any order. Every page is screenshotted into
artifacts/screenshots/.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest

from tests.web import teaching
from tests.web.axe import assert_accessible
from tests.web.conftest import skip_reason
from tests.web.system import EXPERIMENTER_KEY, WebSystem

_REASON = skip_reason()
pytestmark = [pytest.mark.slow, pytest.mark.skipif(_REASON is not None, reason=_REASON or "")]

LAPTOP = {"width": 1280, "height": 800}
#: A 13" laptop at its default scaling (1440×900 CSS pixels, 2× device pixels).
LAPTOP_13 = {"width": 1440, "height": 900}
TRAIN_TIMEOUT_MS = 240_000
SLOW_DOWN = "slow down before sharp turns"
MOON = "fly to the moon"  # no instruction the agent can use: marked so after training

#: Pages opened by the running test: screenshotted as `FAILED-<test>-<n>.png` if it fails.
open_pages: list[Any] = []


@pytest.fixture(autouse=True)
def _screenshot_on_failure(request: pytest.FixtureRequest, screenshots: Path) -> Any:
    yield
    report = getattr(request.node, "report_call", None)
    if report is not None and report.failed:
        for number, page in enumerate(open_pages):
            if not page.is_closed():
                page.screenshot(path=str(screenshots / f"FAILED-{request.node.name}-{number}.png"),
                                full_page=True)
    for page in open_pages:
        if not page.is_closed():
            page.context.close()
    open_pages.clear()


@pytest.fixture(scope="module")
def study_id(web_system: WebSystem) -> int:
    return teaching.new_study(web_system, teaching.unique("web pages"))


@pytest.fixture
def join_code(web_system: WebSystem, study_id: int) -> Any:
    """Enrols a new participant of the given condition; returns its join code."""
    return lambda condition: teaching.enrol(web_system, study_id, teaching.unique(condition),
                                            condition)


@pytest.fixture(scope="module")
def taught_code(web_system: WebSystem, study_id: int) -> str:
    """An InterPReT participant trained and tested once on both instructions."""
    code = teaching.enrol(web_system, study_id, "taught", "interpret")
    teaching.teach(web_system, code, [SLOW_DOWN, MOON])
    return code


@pytest.fixture(scope="module")
def ready_code(web_system: WebSystem, study_id: int) -> str:
    """An InterPReT participant with the four tests a submission needs, not submitted yet."""
    code = teaching.enrol(web_system, study_id, "ready", "interpret")
    teaching.teach(web_system, code, [SLOW_DOWN], tests=4)
    return code


@pytest.fixture(scope="module")
def finished_study(web_system: WebSystem) -> tuple[int, str]:
    """A study of its own (id, name): P01 (InterPReT) tested four times and submitted, P02
    (baseline)."""
    name = teaching.unique("web finished")
    study = teaching.new_study(web_system, name)
    teaching.teach(web_system, teaching.enrol(web_system, study, "P01", "interpret"),
                   [SLOW_DOWN], tests=4, submit=True)
    teaching.enrol(web_system, study, "P02", "baseline")
    return study, name


def _page(browser: Any, system: WebSystem, viewport: dict[str, int] = LAPTOP) -> Any:
    context = browser.new_context(viewport=viewport, base_url=system.url)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.js_errors = errors
    page.set_default_timeout(60_000)  # the machine may be busy with other work
    open_pages.append(page)
    return page


def _shot(page: Any, folder: Path, name: str) -> None:
    page.screenshot(path=str(folder / f"{name}.png"), full_page=True)


def _check_page_basics(page: Any) -> None:
    """No horizontal overflow, and every visible control says what it does."""
    overflow = page.evaluate("document.scrollingElement.scrollWidth - window.innerWidth")
    assert overflow <= 1, f"{page.url} is {overflow}px wider than the window"
    unnamed = page.evaluate("""() => [...document.querySelectorAll(
        'button, a[href], input, select, textarea, canvas[tabindex]')]
      .filter((e) => e.offsetParent !== null)
      .filter((e) => {
        const label = e.labels && e.labels.length ? e.labels[0].textContent : '';
        const name = (e.getAttribute('aria-label') || e.getAttribute('title') || label ||
          e.textContent || e.getAttribute('placeholder') || '').trim();
        return !name;
      }).map((e) => e.outerHTML.slice(0, 120))""")
    assert not unnamed, f"controls without a name on {page.url}: {unnamed}"
    assert not page.js_errors, f"script errors on {page.url}: {page.js_errors}"
    assert_accessible(page)  # axe-core: no serious or critical violation


def _join(page: Any, code: str) -> None:
    page.goto("/")
    page.get_by_label("Your join code").fill(code)
    page.get_by_role("button", name="Join").click()
    page.wait_for_url("**/practice")


def test_experimenter_creates_a_study_with_both_conditions(browser: Any, web_system: WebSystem,
                                                           screenshots: Path) -> None:
    page = _page(browser, web_system)
    page.goto("/experimenter")
    page.get_by_role("textbox", name="Experimenter key").fill(EXPERIMENTER_KEY)
    page.get_by_role("button", name="Sign in").click()
    page.locator("#studies-panel").wait_for()
    if not page.locator("#new-study").evaluate("details => details.open"):
        page.get_by_text("Create a study").click()
    page.get_by_role("textbox", name="Name").fill("web pilot")
    page.get_by_role("checkbox", name="Teaching only").check()
    page.get_by_role("button", name="Create study").click()
    page.get_by_text("Created study").wait_for()
    for label, condition in (("P01", "interpret"), ("P02", "baseline")):
        page.get_by_role("textbox", name="Label").fill(label)
        page.get_by_role("combobox", name="Condition").select_option(condition)
        page.get_by_role("button", name="Add participant").click()
        page.get_by_text(f"Enrolled {label}").wait_for()
    rows = page.locator("#participants tbody tr")
    rows.nth(1).wait_for()
    codes = {}
    for i in range(2):
        cells = rows.nth(i).locator("th, td").all_inner_texts()
        codes[cells[0]] = cells[1]
    assert set(codes) == {"P01", "P02"}
    assert all(re.fullmatch(r"[A-Z0-9-]{6,12}", code) for code in codes.values()), codes
    _check_page_basics(page)
    _shot(page, screenshots, "experimenter-new-study")
    page.emulate_media(media="print")  # "Print join codes" prints one card per participant
    cards = page.locator("#cards .card")
    assert cards.count() == 2 and cards.first.is_visible()
    assert codes["P01"] in cards.all_inner_texts()[0]
    _shot(page, screenshots, "experimenter-join-cards-print")
    page.context.close()


def test_participant_instructs_demonstrates_trains_and_reviews(browser: Any,
                                                               web_system: WebSystem,
                                                               screenshots: Path,
                                                               join_code: Any) -> None:
    page = _page(browser, web_system)
    _join(page, join_code("interpret"))
    page.get_by_role("button", name="Start an attempt").wait_for()
    _check_page_basics(page)
    _shot(page, screenshots, "practice")

    page.goto("/home")
    page.locator("#instruction-panel").wait_for()
    page.get_by_label("New instruction").fill(SLOW_DOWN)
    page.get_by_role("button", name="Add", exact=True).click()
    used = page.locator('[data-list="instruction-used"] li')
    used.first.wait_for()
    assert "slow down before sharp turns" in used.first.inner_text()
    # one the agent cannot use: after training it is marked with the reason and a hint
    page.get_by_label("New instruction").fill(MOON)
    page.get_by_role("button", name="Add", exact=True).click()
    used.nth(1).wait_for()
    assert page.get_by_role("button", name="Submit the agent").is_disabled()
    assert "at least 4 times" in page.locator("#submit-reason").inner_text()

    # A demonstration driven with the keyboard.
    page.get_by_role("link", name="Give a demonstration").first.click()
    page.wait_for_url("**/drive")
    page.locator("canvas.map").wait_for()
    # Clicking the map moves the start; the standard start puts it back.
    page.locator("canvas.map").click(position={"x": 60, "y": 60})
    assert page.locator("[name=tile]").input_value() != "0"
    page.get_by_role("button", name="Use the standard start").click()
    assert page.locator("[name=tile]").input_value() == "0"
    page.get_by_role("button", name="Start driving").click()
    page.get_by_text("Drive! Gas").wait_for(timeout=90_000)
    page.keyboard.down("ArrowUp")
    page.wait_for_timeout(900)
    _shot(page, screenshots, "drive-demonstration")
    page.wait_for_timeout(600)
    page.keyboard.down("ArrowLeft")
    page.wait_for_timeout(400)
    page.keyboard.up("ArrowLeft")
    page.wait_for_timeout(1200)
    page.keyboard.up("ArrowUp")
    speed = float(page.locator('[data-readout="speed"] output').inner_text())
    assert speed > 0
    frames = page.evaluate("window.interpretDriveView.frames")
    assert frames > 30, f"the driving view drew only {frames} frames"
    page.keyboard.press("Enter")
    page.get_by_text(re.compile(r"Saved demonstration \d+")).first.wait_for(timeout=30_000)
    steps = int(re.search(r"(\d+) steps", page.locator("#saved li").first.inner_text()).group(1))
    assert steps >= 40, f"only {steps} steps were recorded in ~3 s of driving"
    _check_page_basics(page)
    _shot(page, screenshots, "drive-saved")

    # Train and test; the history gains an entry with its thumbnail and average speed.
    page.goto("/home")
    page.locator('[data-list="demo-used"] li').first.wait_for()
    page.get_by_role("button", name="Train and test the agent").click()
    page.locator("#progress").wait_for()
    page.get_by_text("Trained and tested").wait_for(timeout=TRAIN_TIMEOUT_MS)
    entry = page.locator("#history li").first
    assert re.search(r"avg speed \d+\.\d", entry.inner_text()), entry.inner_text()
    page.locator("#history-chart circle").first.wait_for()
    # The browser's npz reader reads the stored demonstration the thumbnail is drawn from.
    shape = page.evaluate("""async () => {
        const { readNpz } = await import('/static/js/npz.js');
        const { request } = await import('/static/js/api.js');
        const [demo] = await request('/demonstrations');
        const bytes = await request(`/demonstrations/${demo.id}/npz`, {as: 'bytes'});
        const arrays = await readNpz(bytes);
        return [demo.length, arrays.indicators.shape, arrays.tiles.shape];
    }""")
    assert shape[1] == [shape[0], 7] and shape[2] == [shape[0], 8, 7], shape
    _check_page_basics(page)
    _shot(page, screenshots, "home-trained")

    # The strategy: the description, the instructions, the diagram.
    page.get_by_role("link", name="Show agent strategy").click()
    page.wait_for_url("**/strategy")
    # plain words by default, each part with the instruction it came from
    page.locator("#points li").first.wait_for()
    points = page.locator("#points").inner_text()
    assert "How far ahead it looks" in points and "-0.00" not in points, points
    assert "`" not in points and "v_corner" not in points, points
    assert page.locator("#summary").is_hidden()
    page.get_by_role("button", name="Show the technical version").click()
    toggle = page.locator("#technical-toggle")
    assert toggle.get_attribute("aria-expanded") == "true"
    assert toggle.inner_text() == "Hide the technical version"
    page.locator("#summary p").first.wait_for()
    assert len(page.locator("#summary").inner_text()) > 40
    assert "slow down before sharp turns" in page.locator("#instructions").inner_text()
    unusable = page.locator("#unusable-list")
    assert "fly to the moon" in unusable.inner_text() and \
        "I could not use this one" in unusable.inner_text()
    page.locator("#diagram g.node").nth(2).wait_for()
    assert page.locator("#diagram path.edge").count() >= 2
    _check_page_basics(page)
    _shot(page, screenshots, "strategy")

    # Watching the agent: a test drive replayed in the driving view.
    page.goto("/watch")
    page.get_by_role("button", name="Let the agent drive from here").click()
    page.get_by_text(re.compile(r"Test \d+: average speed")).wait_for(timeout=120_000)
    page.wait_for_timeout(1500)
    _check_page_basics(page)
    _shot(page, screenshots, "watch-agent")

    # Two more tests reach the minimum of four; then the agent can be submitted.
    for _ in range(2):
        page.get_by_role("button", name="Let the agent drive from here").click()
        page.wait_for_function("document.querySelector('#status').textContent.startsWith('Test ')"
                               " && !document.querySelector('#go').disabled", timeout=120_000)
    assert "Test 4" in page.locator("#status").inner_text()
    page.context.close()


def test_items_move_between_boxes_by_button_and_by_drag(browser: Any, web_system: WebSystem,
                                                        screenshots: Path,
                                                        taught_code: str) -> None:
    page = _page(browser, web_system)
    _join(page, taught_code)
    page.goto("/home")
    used = page.locator('[data-list="instruction-used"] li')
    unused = page.locator('[data-list="instruction-unused"] li')
    used.first.wait_for()
    moon = used.filter(has_text="fly to the moon")
    assert "I could not use this one" in moon.inner_text()
    # an exact duplicate (case and spaces aside) is refused next to the field
    page.get_by_label("New instruction").fill("  Slow down before SHARP turns")
    page.get_by_role("button", name="Add", exact=True).click()
    error = page.locator("#instruction-text-error")
    error.wait_for()
    assert "already have this instruction" in error.inner_text()
    assert page.get_by_label("New instruction").get_attribute("aria-invalid") == "true"
    # edit (new wording) and delete for good, by keyboard-reachable buttons
    moon.get_by_role("button", name=re.compile("^Edit")).click()
    page.get_by_label(re.compile("^New wording of instruction")).fill("stay on the road")
    page.get_by_role("button", name="Save").click()
    used.filter(has_text="stay on the road").wait_for()
    _shot(page, screenshots, "home-instruction-edited")
    page.once("dialog", lambda dialog: dialog.accept())
    used.filter(has_text="stay on the road").get_by_role(
        "button", name=re.compile("^Delete")).click()
    page.wait_for_function("![...document.querySelectorAll('[data-list=\"instruction-used\"] li')]"
                           ".some((li) => li.textContent.includes('stay on the road'))")
    used.first.get_by_role("button", name=re.compile("^Don’t use")).click()
    unused.first.wait_for()
    assert "slow down before sharp turns" in unused.first.inner_text()
    # the keyboard stays on the moved item
    assert page.evaluate("document.activeElement.closest('li')?.dataset.id") == \
        unused.first.get_attribute("data-id")
    unused.first.drag_to(page.locator('[data-box="instruction"][data-used="true"]'))
    page.wait_for_function("document.querySelectorAll('[data-list=\"instruction-unused\"] li')"
                           ".length === 0")
    demo = page.locator('[data-list="demo-used"] li').first
    demo.drag_to(page.locator('[data-box="demo"][data-used="false"]'))
    page.locator('[data-list="demo-unused"] li').first.wait_for()
    _shot(page, screenshots, "home-moved")
    page.locator('[data-list="demo-unused"] li').first.get_by_role(
        "button", name=re.compile("^Use")).click()
    page.locator('[data-list="demo-used"] li').first.wait_for()
    page.context.close()


# A gamepad cannot exist in a headless browser: this stands in for the Gamepad API's object,
# with the standard mapping the page reads (axes[0] steer, buttons 7/6 triggers, 0 A, 1 B).
FAKE_GAMEPAD = """
window.__pad = {connected: true, mapping: 'standard', axes: [0, 0, 0, 0],
  buttons: Array.from({length: 17}, () => ({pressed: false, value: 0}))};
navigator.getGamepads = () => [window.__pad];
"""


def test_baseline_participant_drives_with_a_gamepad(browser: Any, web_system: WebSystem,
                                                     screenshots: Path, join_code: Any) -> None:
    page = _page(browser, web_system)
    page.add_init_script(FAKE_GAMEPAD)
    _join(page, join_code("baseline"))
    # A practice attempt first: it must never become a demonstration.
    page.get_by_role("button", name="Start an attempt").click()
    page.get_by_text("Go! Cover 90%").wait_for(timeout=90_000)
    page.evaluate("window.__pad.buttons[7].value = 1")
    page.wait_for_timeout(1000)
    page.evaluate("window.__pad.buttons[7].value = 0; window.__pad.buttons[1].pressed = true")
    page.get_by_text("Not passed (given up)").wait_for()
    page.evaluate("window.__pad.buttons[1].pressed = false")
    assert page.locator("#attempts").inner_text() == "1 of 20"
    _shot(page, screenshots, "practice-attempt")
    page.wait_for_timeout(500)  # the discarding reset and the stop reach the simulator
    demos = page.evaluate("""async () => (await import('/static/js/api.js'))
        .request('/demonstrations')""")
    assert demos == [], demos
    page.goto("/drive")
    page.locator("canvas.map").wait_for()
    page.get_by_role("button", name="Start driving").click()
    page.get_by_text("Drive! Gas").wait_for(timeout=90_000)
    page.evaluate("window.__pad.buttons[7].value = 1; window.__pad.axes[0] = 0.3")
    page.wait_for_timeout(2000)
    steps = page.evaluate("window.interpretDriveView.path.x.length")
    page.evaluate("window.__pad.buttons[7].value = 0; window.__pad.buttons[1].pressed = true")
    page.get_by_text(re.compile(r"Saved demonstration \d+")).first.wait_for(timeout=30_000)
    print(f"gamepad drive: {steps} states in 2 s of driving")
    assert steps >= 25
    page.context.close()


def test_baseline_participant_sees_no_instructions_or_strategy(browser: Any,
                                                               web_system: WebSystem,
                                                               screenshots: Path,
                                                               join_code: Any) -> None:
    page = _page(browser, web_system)
    _join(page, join_code("baseline"))
    page.goto("/home")
    page.locator("#demo-panel").wait_for()
    page.wait_for_function("document.body.dataset.condition === 'baseline'")
    assert page.locator("#instruction-panel").is_hidden()
    assert page.get_by_role("link", name="Show agent strategy").count() == 0 or \
        page.get_by_role("link", name="Show agent strategy").is_hidden()
    assert page.locator("nav").get_by_role("link", name="Agent strategy").count() == 0
    _check_page_basics(page)
    _shot(page, screenshots, "home-baseline")
    page.context.close()


def test_pages_fit_a_13_inch_laptop_and_take_the_keyboard(browser: Any, web_system: WebSystem,
                                                          screenshots: Path,
                                                          ready_code: str) -> None:
    page = _page(browser, web_system, LAPTOP_13)
    _join(page, ready_code)
    for path in ("/home", "/drive", "/strategy"):
        page.goto(path)
        page.wait_for_load_state("networkidle")
        _check_page_basics(page)
    _shot(page, screenshots, "strategy-13in")
    page.goto("/home")
    page.wait_for_load_state("networkidle")
    _shot(page, screenshots, "home-13in")
    # Tab reaches the instruction box and Enter adds an instruction, with no mouse.
    for _ in range(40):
        page.keyboard.press("Tab")
        if page.evaluate("document.activeElement.id") == "instruction-text":
            break
    else:
        pytest.fail("Tab never reached the instruction box")
    page.keyboard.type("stay in the middle")
    page.keyboard.press("Enter")
    page.locator('[data-list="instruction-used"] li', has_text="stay in the middle").wait_for()
    submit = page.get_by_role("button", name="Submit the agent")
    page.wait_for_function("!document.querySelector('#submit').disabled")
    page.once("dialog", lambda dialog: dialog.accept())
    submit.click()
    page.get_by_text("Submitted. Thank you!").wait_for()
    page.context.close()


def test_experimenter_sees_both_participants(browser: Any, web_system: WebSystem,
                                             screenshots: Path,
                                             finished_study: tuple[int, str]) -> None:
    page = _page(browser, web_system, LAPTOP_13)
    page.goto("/experimenter")
    page.get_by_role("textbox", name="Experimenter key").fill(EXPERIMENTER_KEY)
    page.get_by_role("button", name="Sign in").click()
    page.locator("#studies-panel").wait_for()
    study, name = finished_study
    page.get_by_role("combobox", name="Study").select_option(str(study))
    page.locator("#study-meta", has_text=name).wait_for()
    rows = page.locator("#participants tbody tr")
    rows.nth(1).wait_for()
    text = {rows.nth(i).locator("th").inner_text(): rows.nth(i).inner_text() for i in range(2)}
    assert set(text) == {"P01", "P02"}
    assert "InterPReT" in text["P01"] and "baseline" in text["P02"]
    tests = int(re.search(r"(\d+) / 4", text["P01"]).group(1))
    assert tests >= 4, text["P01"]  # the drive after training and three watched test drives
    assert "\tdone\t" in text["P01"]
    with page.expect_download() as download:
        page.get_by_role("button", name="Export participants (CSV)").click()
    lines = Path(download.value.path()).read_text().splitlines()
    assert lines[0].startswith("study_id,study_name,id,label,join_code,condition")
    assert sorted(line.split(",")[3] for line in lines[1:]) == ["P01", "P02"]

    # The quick evaluation of the submitted agent, followed here, then exported.
    page.locator('tr[data-participant]', has_text="P01").get_by_role("button",
                                                                     name="Evaluate").click()
    page.locator("#jobs li", has_text="succeeded").wait_for(timeout=300_000)
    page.locator('[data-summary]', has_text="mean EAS").wait_for()
    _check_page_basics(page)
    _shot(page, screenshots, "experimenter-participants")
    with page.expect_download() as download:
        page.get_by_role("button", name="Export evaluations (CSV)").click()
    rows = Path(download.value.path()).read_text().splitlines()
    assert len(rows) > 1, rows
    assert rows[1].split(",")[2] == "P01"
    page.context.close()


