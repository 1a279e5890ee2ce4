"""Driving made for laypeople (issue #12), in a real headless Chromium against the real system.

The start picker opens on the track's suggested start and snaps a map click to the road, saying
which side is the driver's left; the gamepad is read through the Gamepad API with a standard
mapping and with a raw one whose triggers are axes (the page's `navigator.getGamepads` is the one
fake: no pad exists here), with dead zones on stick and triggers, an indicator and a hint naming
the controls in use; a participant replays their own demonstration from the home page; a second
tab cannot drive while the first does, and is told so in a sentence; the view draws nothing while
nothing changes. Screenshots go to var/screenshots/12-driving/.
"""

from __future__ import annotations

import math
import re
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest

from interpretrt.carracing.beginner_start import beginner_start_tile
from interpretrt.carracing.env import StructuredCarRacing
from tests.web.conftest import skip_reason
from tests.web.system import EXPERIMENTER_KEY, WebSystem
from tests.web.test_pages import _check_page_basics

_REASON = skip_reason()
pytestmark = [pytest.mark.slow, pytest.mark.skipif(_REASON is not None, reason=_REASON or "")]

LAPTOP = {"width": 1280, "height": 800}
BOSS = {"Authorization": f"Bearer {EXPERIMENTER_KEY}"}
SHOTS = Path(__file__).resolve().parents[2] / "var" / "screenshots" / "12-driving"
STUDY_TRACK = 0  # the gateway's default track

# The one fake: a Gamepad API the test drives (`window.__pads`), and a record of the actions the
# page sends on the drive socket (`window.__actions`).
FAKE_PADS = """
window.__pads = [];
Object.defineProperty(navigator, 'getGamepads', {configurable: true,
  value: () => window.__pads});
window.__pad = (mapping, axes, buttons) => {
  window.__pads = [{id: mapping ? 'Test pad (standard)' : 'Test pad (raw HID)', index: 0,
    connected: true, mapping, timestamp: performance.now(), axes,
    buttons: buttons.map((v) => ({pressed: v > 0.5, touched: v > 0, value: v}))}];
  window.dispatchEvent(new Event('gamepadconnected'));
};
window.__actions = [];
const send = WebSocket.prototype.send;
WebSocket.prototype.send = function (data) {
  try {
    const message = JSON.parse(data);
    if (message.type === 'action') window.__actions.push(message.action);
  } catch (error) { /* not ours to judge */ }
  return send.call(this, data);
};
"""


@pytest.fixture(scope="module")
def join_codes(web_system: WebSystem) -> dict[str, str]:
    api = web_system.url + "/api/v1"
    made = httpx.post(f"{api}/studies", headers=BOSS, timeout=60,
                      json={"name": f"driving-{uuid.uuid4().hex[:6]}"})  # teaching only
    made.raise_for_status()
    codes = {}
    for label in ("G01", "T01", "R01"):
        enrolled = httpx.post(f"{api}/studies/{made.json()['id']}/participants", headers=BOSS,
                              json={"label": label, "condition": "interpret"}, timeout=60)
        enrolled.raise_for_status()
        codes[label] = str(enrolled.json()["join_code"])
    return codes


@pytest.fixture
def context(browser: Any, web_system: WebSystem) -> Iterator[Any]:
    SHOTS.mkdir(parents=True, exist_ok=True)
    context = browser.new_context(viewport=LAPTOP, base_url=web_system.url)
    context.add_init_script(FAKE_PADS)
    context.set_default_timeout(60_000)  # the machine may be busy with other work
    yield context
    context.close()


def _page(context: Any) -> Any:
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.js_errors = errors
    return page


def _join_and_open_drive(context: Any, code: str) -> Any:
    page = _page(context)
    page.goto("/")
    page.get_by_label("Your join code").fill(code)
    page.get_by_role("button", name="Join").click()
    page.wait_for_url("**/practice")
    page.goto("/drive")
    page.locator("canvas.map").wait_for()
    page.wait_for_function("document.querySelector('[data-show=where]').textContent !== ''")
    return page


def _start_driving(page: Any) -> None:
    page.get_by_role("button", name=re.compile("Start driving|Drive again")).click()
    page.get_by_text("Drive! Gas").wait_for(timeout=90_000)


def _drive_a_little(page: Any, states: int = 12) -> None:
    """Let the drive run for `states` more states (a drive of none is nothing to keep)."""
    start = page.evaluate("window.interpretDriveView.path.x.length")
    page.wait_for_function(f"window.interpretDriveView.path.x.length >= {start + states}")


def _stop_and_keep(page: Any) -> int:
    """Answer the Stop dialog with "keep"; the id of the demonstration kept."""
    before = page.locator("#saved li").count()
    dialog = page.locator('dialog[data-dialog="drive-choice"]')
    dialog.wait_for(timeout=30_000)
    dialog.get_by_role("button", name="Keep but don’t use").click()
    item = page.locator("#saved li").nth(before)
    item.wait_for()
    return int(item.get_attribute("data-demo"))


def _map_point(page: Any, tile: int, offset: float) -> dict[str, float]:
    """The CSS pixel on the picker's map of the point `offset` track units left of `tile`'s
    centre line, and the map's scale (CSS pixels per track unit)."""
    return page.evaluate("""async ([tile, offset]) => {
        const { fitTransform, loadTrack, toCanvas } = await import('/static/js/track.js');
        const track = await loadTrack();
        const map = document.querySelector('canvas.map');
        const ratio = map.width / map.getBoundingClientRect().width;
        const t = fitTransform(track, map.width, map.height);
        const [cx, cy] = track.centre_line[tile];
        const h = track.headings[tile];
        const w = offset * track.world_per_track_unit;
        const p = toCanvas(t, cx - Math.sin(h) * w, cy + Math.cos(h) * w);
        return { x: p.x / ratio, y: p.y / ratio, scale: t.s * track.world_per_track_unit / ratio };
    }""", [tile, offset])


def _click_map(page: Any, tile: int, offset: float) -> None:
    point = _map_point(page, tile, offset)
    page.locator("canvas.map").click(position={"x": point["x"], "y": point["y"]})


def test_the_picker_opens_on_a_straight_and_snaps_clicks_to_the_road(
        context: Any, join_codes: dict[str, str]) -> None:
    env = StructuredCarRacing()
    try:
        env.reset(seed=STUDY_TRACK)
        assert env.geometry is not None
        suggested = beginner_start_tile(env.geometry)
    finally:
        env.close()
    assert suggested != 0  # on this track tile 0 has a bend ahead, so the test means something
    page = _join_and_open_drive(context, join_codes["R01"])
    assert page.locator("[name=tile]").input_value() == str(suggested)
    where = page.locator("[data-show=where]")
    assert "suggested start, with a straight ahead" in where.inner_text()
    page.locator("#picker").screenshot(path=str(SHOTS / "picker-suggested-start.png"))

    tile = 40
    scale = _map_point(page, tile, 0.0)["scale"]
    print(f"map scale: {scale:.1f} CSS px per track unit")
    pixel = 1.5 / scale  # a click may land a pixel or so off: the offsets leave room for it
    # A click beside the road (0.30 off the centre: grass) starts on the centre line.
    _click_map(page, tile, 0.30 + pixel)
    assert abs(int(page.locator("[name=tile]").input_value()) - tile) <= 2
    assert page.locator("[name=offset]").input_value() == "0.00"
    assert "on the centre line" in where.inner_text()
    # A click on the road keeps its side, and the page says which side that is.
    _click_map(page, tile, 0.10)
    left = float(page.locator("[name=offset]").input_value())
    assert 0 < left <= 0.16, left
    assert "to the left of the centre line (the driver's left" in where.inner_text()
    page.locator("#picker").screenshot(path=str(SHOTS / "picker-left-of-centre.png"))
    _click_map(page, tile, -0.10)
    right = float(page.locator("[name=offset]").input_value())
    assert -0.16 <= right < 0, right
    assert "to the right of the centre line (the driver's right" in where.inner_text()
    # The standard start is still one click away, and the suggested one too.
    page.get_by_role("button", name="Use the standard start").click()
    assert page.locator("[name=tile]").input_value() == "0"
    page.get_by_role("button", name="Use the suggested start").click()
    assert page.locator("[name=tile]").input_value() == str(suggested)
    _check_page_basics(page)
    page.screenshot(path=str(SHOTS / "drive-page.png"), full_page=True)


def test_the_view_draws_only_when_something_changed(context: Any,
                                                    join_codes: dict[str, str]) -> None:
    page = _join_and_open_drive(context, join_codes["R01"])
    frames = "window.interpretDriveView.frames"
    page.wait_for_function(f"{frames} > 0")
    page.wait_for_timeout(500)  # the first layout settles
    idle = page.evaluate(frames)
    page.wait_for_timeout(1500)
    assert page.evaluate(frames) == idle, "the view redrew with nothing changed"
    # Moving the start moves the car shown: one more frame (or a few), not a stream.
    page.locator("[name=heading]").fill("30")
    page.wait_for_function(f"{frames} > {idle}")
    after = page.evaluate(frames)
    page.wait_for_timeout(1000)
    assert page.evaluate(frames) == after
    _start_driving(page)
    page.keyboard.down("ArrowUp")
    began = page.evaluate(f"[{frames}, window.interpretDriveView.path.x.length, performance.now()]")
    page.wait_for_function("window.interpretDriveView.path.x.length >= 30")
    ended = page.evaluate(f"[{frames}, window.interpretDriveView.path.x.length, performance.now()]")
    page.keyboard.up("ArrowUp")
    drawn, states, ms = (ended[i] - began[i] for i in range(3))
    print(f"frames drawn: idle 0 in 1.5 s; driving {drawn} for {states} states in {ms:.0f} ms "
          f"({1000 * drawn / ms:.0f} frames/s)")
    assert drawn > 20  # a drive draws as the car moves
    page.keyboard.press("Enter")
    _stop_and_keep(page)


def _wait_for_text(page: Any, selector: str, text: str) -> None:
    page.wait_for_function("([selector, text]) => document.querySelector(selector)"
                           ".textContent.includes(text)", arg=[selector, text])


def _wait_for_action(page: Any, expected: list[float]) -> None:
    page.wait_for_function(
        "(want) => { const a = window.__actions[window.__actions.length - 1];"
        " return !!a && a.every((v, i) => Math.abs(v - want[i]) < 0.002); }",
        arg=expected, timeout=30_000)


def _rescaled(value: float, zone: float) -> float:
    return 0.0 if abs(value) <= zone else math.copysign((abs(value) - zone) / (1 - zone), value)


def test_a_gamepad_drives_with_either_mapping(context: Any, join_codes: dict[str, str]) -> None:
    page = _join_and_open_drive(context, join_codes["G01"])
    indicator = page.locator("#pad-status")
    _wait_for_text(page, "#pad-status", "No gamepad")
    buttons = [0.0] * 17

    # A standard mapping: triggers are buttons 6 and 7.
    page.evaluate("([axes, buttons]) => window.__pad('standard', axes, buttons)",
                  [[0.0, 0.0, 0.0, 0.0], buttons])
    page.wait_for_function("document.querySelector('#pad-status').dataset.pad === 'connected'")
    assert "Gamepad connected: Test pad (standard) (standard layout)" in indicator.inner_text()
    _start_driving(page)
    assert "right trigger (or ↑)" in page.locator("#status").inner_text()
    press = list(buttons)
    press[7], press[6] = 0.6, 0.0
    page.evaluate("([axes, buttons]) => window.__pad('standard', axes, buttons)",
                  [[0.55, 0.0, 0.0, 0.0], press])
    _wait_for_action(page, [round(_rescaled(0.55, 0.1), 3), round(_rescaled(0.6, 0.05), 3), 0.0])
    # Driving with the pad, the hint names only the pad's controls.
    _wait_for_text(page, "#status", "Drive! Gas with the right trigger, steer with the left stick")
    page.screenshot(path=str(SHOTS / "drive-gamepad-standard.png"), full_page=True)
    # Inside the dead zones, stick and triggers read 0.
    rest = list(buttons)
    rest[7], rest[6] = 0.04, 0.03
    page.evaluate("([axes, buttons]) => window.__pad('standard', axes, buttons)",
                  [[0.08, 0.0, 0.0, 0.0], rest])
    _wait_for_action(page, [0.0, 0.0, 0.0])
    # B stops the drive: the choice of what to keep follows.
    _drive_a_little(page)
    stop = list(buttons)
    stop[1] = 1.0
    page.evaluate("([axes, buttons]) => window.__pad('standard', axes, buttons)",
                  [[0.0, 0.0, 0.0, 0.0], stop])
    _stop_and_keep(page)
    page.evaluate("([axes, buttons]) => window.__pad('standard', axes, buttons)",
                  [[0.0, 0.0, 0.0, 0.0], buttons])

    # A raw ("") mapping with six axes: the triggers are axes 2 and 5, resting at -1. Before its
    # first pull such an axis may read 0, which must not be taken for a half-pressed trigger.
    raw_buttons = [0.0] * 12
    page.evaluate("([axes, buttons]) => window.__pad('', axes, buttons)",
                  [[0.0, 0.0, 0.0, 0.0, 0.0, 0.0], raw_buttons])
    _wait_for_text(page, "#pad-status", "triggers read as axes")
    page.locator("#pad-status").screenshot(path=str(SHOTS / "gamepad-indicator-raw.png"))
    _start_driving(page)
    _wait_for_action(page, [0.0, 0.0, 0.0])
    page.evaluate("([axes, buttons]) => window.__pad('', axes, buttons)",
                  [[-0.3, 0.0, -1.0, 0.0, 0.0, 0.5], raw_buttons])
    _wait_for_action(page, [round(_rescaled(-0.3, 0.1), 3), round(_rescaled(0.75, 0.05), 3), 0.0])
    page.evaluate("([axes, buttons]) => window.__pad('', axes, buttons)",
                  [[0.0, 0.0, 1.0, 0.0, 0.0, -1.0], raw_buttons])
    _wait_for_action(page, [0.0, 0.0, 1.0])  # left trigger pulled all the way: full brake
    page.screenshot(path=str(SHOTS / "drive-gamepad-raw.png"), full_page=True)
    stop = list(raw_buttons)
    stop[1] = 1.0
    page.evaluate("([axes, buttons]) => window.__pad('', axes, buttons)",
                  [[0.0, 0.0, -1.0, 0.0, 0.0, -1.0], stop])
    _stop_and_keep(page)

    # The pad unplugged: the indicator says so, and the keyboard hint comes back.
    page.evaluate("() => { window.__pads = [];"
                  " window.dispatchEvent(new Event('gamepaddisconnected')); }")
    _wait_for_text(page, "#pad-status", "No gamepad")
    _start_driving(page)
    assert "Gas with ↑ or W" in page.locator("#status").inner_text()
    _drive_a_little(page)
    page.keyboard.press("Enter")
    _stop_and_keep(page)
    _check_page_basics(page)


def test_a_participant_replays_their_own_demonstration(context: Any,
                                                      join_codes: dict[str, str]) -> None:
    page = _join_and_open_drive(context, join_codes["T01"])
    _start_driving(page)
    page.keyboard.down("ArrowUp")
    page.wait_for_function("window.interpretDriveView.path.x.length >= 60")
    page.keyboard.up("ArrowUp")
    live = page.evaluate("""() => { const p = window.interpretDriveView.path;
        return { x: p.x.slice(), y: p.y.slice() }; }""")
    page.keyboard.press("Enter")
    demo_id = _stop_and_keep(page)

    page.goto("/home")
    link = page.get_by_role("link", name=f"Replay demonstration {demo_id}")
    link.wait_for()
    _check_page_basics(page)
    page.screenshot(path=str(SHOTS / "home-demonstration-replay-link.png"), full_page=True)
    link.click()
    page.wait_for_url(f"**/watch?demonstration={demo_id}")
    page.get_by_text(f"Replaying your demonstration {demo_id}").wait_for(timeout=60_000)
    assert page.locator("#page-h1").inner_text() == f"Replay of your demonstration {demo_id}"
    assert page.locator("#replay-controls").is_visible()
    assert not page.locator("#go").is_visible()  # nothing here starts a test of the agent
    # Where the start picker was: what the drive was, and the way to give another one.
    about = page.locator("#picker").inner_text()
    assert f"Demonstration {demo_id}:" in about and "Give another demonstration" in about, about
    steps = int(page.locator("#scrub").get_attribute("max")) + 1
    record = page.evaluate(f"""async () => {{
        const {{ request }} = await import('/static/js/api.js');
        return request('/demonstrations/{demo_id}'); }}""")
    assert steps == record["length"]
    page.wait_for_function("Number(document.querySelector('#scrub').value) >= 20")
    page.screenshot(path=str(SHOTS / "watch-own-demonstration.png"), full_page=True)
    # The replayed path is where the car really went: each replayed position lies within a
    # world unit or so of the position the live drive showed at that step.
    replayed = page.evaluate("""async (id) => {
        const { request } = await import('/static/js/api.js');
        const { readNpz } = await import('/static/js/npz.js');
        const { demonstrationTrajectory, loadTrack } = await import('/static/js/track.js');
        const record = await request(`/demonstrations/${id}`);
        const arrays = await readNpz(await request(`/demonstrations/${id}/npz`, { as: 'bytes' }));
        const t = demonstrationTrajectory(await loadTrack(), record.start, arrays);
        return { x: t.x, y: t.y };
    }""", demo_id)
    n = min(len(live["x"]), len(replayed["x"]))
    assert n >= 50
    # The live path has one point per state (the ready state first), as the recording does.
    errors = [math.hypot(live["x"][i] - replayed["x"][i], live["y"][i] - replayed["y"][i])
              for i in range(n)]
    print(f"replay vs live drive: worst {max(errors):.3f}, mean {sum(errors) / n:.3f} world units "
          f"over {n} steps")
    bad = [i for i, e in enumerate(errors) if e >= 1.0]
    assert not bad, (f"replay strays from the drive from step {bad[0]} of {n}: "
                     f"{[round(e, 2) for e in errors[max(0, bad[0] - 3):bad[0] + 3]]}, "
                     f"live {live['x'][bad[0]]:.1f},{live['y'][bad[0]]:.1f} replay "
                     f"{replayed['x'][bad[0]]:.1f},{replayed['y'][bad[0]]:.1f}")
    # Paused and scrubbed by hand, like a test drive.
    if page.locator("#play").get_attribute("aria-pressed") == "true":
        page.locator("#play").click()
    page.locator("#scrub").fill("5")
    assert page.locator("#replay-time").inner_text().startswith("0.2 s")
    _check_page_basics(page)


def test_a_second_tab_is_told_it_cannot_drive_at_the_same_time(
        context: Any, join_codes: dict[str, str]) -> None:
    first = _join_and_open_drive(context, join_codes["T01"])
    _start_driving(first)
    second = _page(context)  # the same browser profile: the same participant
    second.goto("/drive")
    second.locator("canvas.map").wait_for()
    second.get_by_role("button", name="Start driving").click()
    sentence = ("You are already driving in another tab or window; finish or stop that drive "
                "first.")
    second.get_by_text(sentence).wait_for(timeout=60_000)
    assert second.locator("#go").is_enabled()  # once the other drive is over, it may drive
    assert second.locator("#stop").is_disabled()
    second.screenshot(path=str(SHOTS / "second-tab-refused.png"), full_page=True)
    _check_page_basics(second)
    # A practice attempt in another tab is refused the same way, and is no attempt at all.
    practice = _page(context)
    practice.goto("/practice")
    practice.get_by_role("button", name="Start an attempt").click()
    practice.get_by_text(sentence).wait_for(timeout=60_000)
    practice.wait_for_function("!document.querySelector('#go').disabled")
    practice.wait_for_timeout(500)  # the socket's close is handled: the sentence stays
    assert practice.locator("#status").inner_text() == sentence
    practice.screenshot(path=str(SHOTS / "practice-second-tab-refused.png"), full_page=True)
    practice.close()
    # The first tab drove on, undisturbed; once it stops, the second tab drives.
    _drive_a_little(first)
    first.keyboard.press("Enter")
    _stop_and_keep(first)
    _start_driving(second)
    _drive_a_little(second)
    second.keyboard.press("Enter")
    _stop_and_keep(second)
