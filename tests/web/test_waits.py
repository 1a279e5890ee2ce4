"""Every wait visible on the participant's side (issue #12), in a real headless Chromium against
the real system (the launcher's store, simulator and workers, and the gateway serving the pages).

* A test drive is streamed while the simulator computes it: the watch page moves the car and shows
  "step N of 1000" before the drive is over, and the stored rollout is exactly the drive a plain
  `POST /rollouts` makes from the same start.
* The live drive page says when the simulation runs slower than 25 steps a second (a link that
  holds every simulator message back stands in for a loaded simulator).
* The training bar moves from the first batch, and the loss chart has a labelled scale.
* A gateway that stops answering (its real process stopped, then started again) gets one banner,
  the request waits and is sent again, and nothing typed is lost.

Screenshots go to var/screenshots/12-waits/.
"""

from __future__ import annotations

import io
import json
import re
import time
import uuid
from pathlib import Path
from typing import Any

import httpx
import numpy as np
import pytest

from tests.gateway.sse import read_events
from tests.web.axe import assert_accessible
from tests.web.conftest import skip_reason
from tests.web.system import EXPERIMENTER_KEY, WebSystem
from tests.web.teaching import JOB_TIMEOUT_S, wait_job

_REASON = skip_reason()
pytestmark = [pytest.mark.slow, pytest.mark.skipif(_REASON is not None, reason=_REASON or "")]

LAPTOP = {"width": 1280, "height": 800}
BOSS = {"Authorization": f"Bearer {EXPERIMENTER_KEY}"}
SHOTS = Path(__file__).resolve().parents[2] / "var" / "screenshots" / "12-waits"
BANNER = "The server is not answering — retrying…"

# Holds every message from the server back by `window.__wsDelay` ms before the page sees it: the
# page then waits that much longer for each state, as it does for a loaded simulator.
SLOW_LINK = """
window.__wsDelay = 0;
const NativeSocket = window.WebSocket;
window.WebSocket = class extends NativeSocket {
  set onmessage(handler) {
    super.onmessage = (event) => {
      if (window.__wsDelay > 0) setTimeout(() => handler(event), window.__wsDelay);
      else handler(event);
    };
  }
};
"""


@pytest.fixture(scope="module")
def shots() -> Path:
    SHOTS.mkdir(parents=True, exist_ok=True)
    return SHOTS


def _expert_demonstration() -> bytes:
    from interpretrt.carracing.rollout import rollout
    from interpretrt.carracing.suite import teacher_batch_policy

    return rollout(teacher_batch_policy("expert"), 0, max_steps=400) \
        .to_demonstration("teacher:expert").to_npz()



def _page(browser: Any, system: WebSystem, init_script: str | None = None) -> Any:
    context = browser.new_context(viewport=LAPTOP, base_url=system.url)
    if init_script:
        context.add_init_script(init_script)
    context.set_default_timeout(60_000)  # the machine may be busy with other work
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.js_errors = errors
    return page


def _sign_in(page: Any, token: dict[str, Any]) -> None:
    """This browser is the participant (their token where the pages keep it)."""
    page.goto("/")
    page.evaluate("(joined) => localStorage.setItem('interpret.participant', "
                  "JSON.stringify(joined))", token)


@pytest.fixture(scope="module")
def participant(web_system: WebSystem) -> dict[str, Any]:
    """A participant of a teaching-only study with one expert demonstration, not trained yet."""
    api = web_system.url + "/api/v1"
    study = httpx.post(f"{api}/studies", headers=BOSS, json={
        "name": f"waits-{uuid.uuid4().hex[:6]}", "min_tests": 1})
    study.raise_for_status()
    enrolled = httpx.post(f"{api}/studies/{study.json()['id']}/participants", headers=BOSS,
                          json={"label": "W12", "condition": "interpret"})
    enrolled.raise_for_status()
    joined = httpx.post(f"{api}/join", json={"join_code": enrolled.json()["join_code"]})
    joined.raise_for_status()
    me = {"Authorization": f"Bearer {joined.json()['token']}"}
    added = httpx.post(f"{api}/demonstrations", headers=me, content=_expert_demonstration())
    assert added.status_code == 201, added.text
    return {"api": api, "me": me, "joined": joined.json()}


@pytest.fixture(scope="module")
def trained(participant: dict[str, Any]) -> dict[str, Any]:
    api, me = participant["api"], participant["me"]
    job = httpx.post(f"{api}/train-and-test", headers=me, json={})
    job.raise_for_status()
    wait_job(api, me, job.json()["id"])
    return participant


def _stream(api: str, me: dict[str, str], body: dict[str, Any]) -> tuple[list[dict], int]:
    lines: list[dict[str, Any]] = []
    reads = 0
    with httpx.stream("POST", f"{api}/rollouts/stream", headers=me, json=body,
                      timeout=httpx.Timeout(10.0, read=180.0)) as response:
        assert response.status_code == 200, response.read()
        assert response.headers["content-type"].startswith("application/x-ndjson")
        for line in response.iter_lines():
            reads += 1
            if line:
                lines.append(json.loads(line))
    return lines, reads


def _npz(api: str, me: dict[str, str], rollout_id: int) -> dict[str, np.ndarray]:
    data = httpx.get(f"{api}/rollouts/{rollout_id}/trajectory", headers=me)
    assert data.status_code == 200, data.text
    with np.load(io.BytesIO(data.content), allow_pickle=False) as arrays:
        return {name: arrays[name] for name in arrays.files}


# --- the streamed test drive ---------------------------------------------------------------------


def test_a_streamed_test_drive_is_stored_exactly_as_a_plain_one(trained: dict[str, Any]) -> None:
    api, me = trained["api"], trained["me"]
    body = {"start": {"tile": 12, "speed": 20.0}, "max_steps": 160}
    before = httpx.get(f"{api}/me", headers=me).json()["tested_count"]
    lines, _ = _stream(api, me, body)
    assert lines[0]["type"] == "start" and lines[0]["max_steps"] == 160
    steps = [line for line in lines if line["type"] == "step"]
    assert lines[-1]["type"] == "result" and len(lines) == len(steps) + 2
    streamed = lines[-1]["rollout"]
    assert [line["step"] for line in steps] == list(range(streamed["trajectory"]["steps"]))
    assert [line["x"] for line in steps] == streamed["trajectory"]["pose"]["x"]
    assert streamed["tested_count"] == before + 1  # a streamed drive counts as one test

    plain = httpx.post(f"{api}/rollouts", headers=me, json=body, timeout=180)
    assert plain.status_code == 201, plain.text
    plain_view = plain.json()
    assert plain_view["tested_count"] == before + 2
    assert streamed["trajectory"] == plain_view["trajectory"]
    assert streamed["metrics"] == plain_view["metrics"] and streamed["eas"] == plain_view["eas"]
    stored, stored_plain = (_npz(api, me, streamed["id"]), _npz(api, me, plain_view["id"]))
    assert stored.keys() == stored_plain.keys()
    for name in stored:  # bit for bit
        assert stored[name].dtype == stored_plain[name].dtype
        assert stored[name].tobytes() == stored_plain[name].tobytes(), name


def test_a_refused_streamed_test_drive_is_a_plain_error(trained: dict[str, Any]) -> None:
    api, me = trained["api"], trained["me"]
    refused = httpx.post(f"{api}/rollouts/stream", headers=me,
                         json={"start": {"tile": 100000}, "max_steps": 5}, timeout=60)
    assert refused.status_code == 422, refused.text
    assert "tile" in refused.json()["error"]["message"]


def test_one_streamed_drive_at_a_time_and_a_browser_that_leaves_frees_its_place(
        trained: dict[str, Any]) -> None:
    api, me = trained["api"], trained["me"]
    body = {"start": {"tile": 3}, "max_steps": 1000}
    tests_before = httpx.get(f"{api}/me", headers=me).json()["tested_count"]
    with httpx.stream("POST", f"{api}/rollouts/stream", headers=me, json=body,
                      timeout=httpx.Timeout(10.0, read=180.0)) as first:
        lines = first.iter_lines()
        assert json.loads(next(lines))["type"] == "start"
        assert json.loads(next(lines))["type"] == "step"
        second = httpx.post(f"{api}/rollouts/stream", headers=me, json=body, timeout=60)
        assert second.status_code == 429, second.text  # a plain refusal, not a stream
        assert second.json()["error"]["code"] == "test_drive_running"
    # The first browser left mid-drive: its place is freed (and nothing was stored for it).
    deadline = time.monotonic() + 60
    while True:
        again = httpx.post(f"{api}/rollouts/stream", headers=me,
                           json={**body, "max_steps": 5}, timeout=120)
        if again.status_code != 429 or time.monotonic() > deadline:
            break
        time.sleep(0.5)
    assert again.status_code == 200, again.text
    assert [json.loads(line)["type"] for line in again.text.splitlines()][-1] == "result"
    assert httpx.get(f"{api}/me", headers=me).json()["tested_count"] == tests_before + 1


def test_the_watch_page_shows_the_drive_while_it_is_computed(browser: Any, web_system: WebSystem,
                                                             trained: dict[str, Any],
                                                             shots: Path) -> None:
    page = _page(browser, web_system)
    _sign_in(page, trained["joined"])
    page.goto("/watch")
    go = page.get_by_role("button", name="Let the agent drive from here")
    page.wait_for_function("!document.querySelector('#go').disabled")
    go.click()
    # Mid-drive: the bar counts the computed steps, the car has moved, and the drive is not
    # over yet (the status still says the agent is driving).
    page.wait_for_function("""() => {
      const m = (document.querySelector('#drive-progress-count') || {}).textContent?.match(
        /^step (\\d+) of 1000$/);
      return m && Number(m[1]) >= 40;
    }""", timeout=120_000)
    during = page.evaluate("""() => ({
      count: document.querySelector('#drive-progress-count').textContent,
      status: document.querySelector('#status').textContent,
      time: document.querySelector('#replay-time').textContent,
      path: window.interpretDriveView.path.x.length,
      bar: document.querySelector('#drive-progress-bar').value,
    })""")
    assert during["status"].startswith("The agent is driving"), during
    assert during["path"] >= 2 and during["bar"] >= 40, during  # the car is moving already
    assert during["time"].endswith("so far"), during
    page.screenshot(path=str(shots / "watch-streaming-mid-drive.png"), full_page=True)
    assert_accessible(page)

    page.get_by_text(re.compile(r"Test \d+: average speed")).wait_for(timeout=180_000)
    after = page.evaluate("""() => ({
      label: document.querySelector('#drive-progress-label').textContent,
      count: document.querySelector('#drive-progress-count').textContent,
      steps: window.interpretDriveView.path.x.length,
    })""")
    assert after["label"] == "Drive computed", after
    assert re.fullmatch(r"all 1000 steps|\d+ steps \(the drive ended before step 1000\)",
                        after["count"]), after
    page.wait_for_timeout(1000)
    page.screenshot(path=str(shots / "watch-streaming-done.png"), full_page=True)
    assert_accessible(page)
    assert not page.js_errors, page.js_errors
    page.context.close()


# --- the live drive's rate ---------------------------------------------------------------------


def test_the_drive_page_says_when_the_simulation_runs_slower_than_real_time(
        browser: Any, web_system: WebSystem, participant: dict[str, Any], shots: Path) -> None:
    page = _page(browser, web_system, SLOW_LINK)
    _sign_in(page, participant["joined"])
    page.goto("/drive")
    page.wait_for_function("!document.querySelector('#go').disabled")
    page.evaluate("window.__wsDelay = 90")  # each state reaches the page 90 ms late
    page.get_by_role("button", name="Start driving").click()
    notice = page.locator("#sim-rate")
    notice.wait_for(state="visible", timeout=60_000)
    text = notice.inner_text()
    match = re.fullmatch(r"The simulation is running slower than real time \((\d+) steps? a "
                         r"second instead of 25\): your drive still counts, but the car moves "
                         r"in slow motion\.", text)
    assert match, text
    measured = float(page.evaluate("document.body.dataset.simRate"))
    assert int(match.group(1)) < 22 and abs(int(match.group(1)) - measured) <= 1.5, (text,
                                                                                      measured)
    page.screenshot(path=str(shots / "drive-slow-simulation-notice.png"), full_page=True)
    assert_accessible(page)

    # At full speed again the notice follows the measured rate: shown only below 25 Hz.
    page.evaluate("window.__wsDelay = 0")
    page.wait_for_timeout(3000)
    for _ in range(5):
        state = page.evaluate("""() => ({rate: Number(document.body.dataset.simRate),
                                          shown: !document.querySelector('#sim-rate').hidden})""")
        assert state["shown"] == (state["rate"] < 23.5) or 22 <= state["rate"] < 23.5, state
        page.wait_for_timeout(400)
    page.get_by_role("button", name="Stop and save").click()
    page.get_by_role("dialog").wait_for()
    assert notice.is_hidden()  # the drive is over: no rate to speak of
    assert not page.js_errors, page.js_errors
    page.context.close()


def test_a_practice_attempt_says_so_too(browser: Any, web_system: WebSystem,
                                        participant: dict[str, Any], shots: Path) -> None:
    page = _page(browser, web_system, SLOW_LINK)
    _sign_in(page, participant["joined"])
    page.goto("/practice")
    page.wait_for_function("!document.querySelector('#go').disabled")
    page.evaluate("window.__wsDelay = 90")
    page.get_by_role("button", name="Start an attempt").click()
    notice = page.locator("#sim-rate")
    notice.wait_for(state="visible", timeout=60_000)
    assert re.match(r"The simulation is running slower than real time \(\d+ steps? a second "
                    r"instead of 25\)", notice.inner_text()), notice.inner_text()
    page.screenshot(path=str(shots / "practice-slow-simulation-notice.png"), full_page=True)
    assert_accessible(page)
    assert not page.js_errors, page.js_errors
    page.context.close()


# --- training progress ---------------------------------------------------------------------------


def test_the_training_bar_moves_from_the_first_batch_and_the_loss_has_a_scale(
        browser: Any, web_system: WebSystem, trained: dict[str, Any], shots: Path) -> None:
    api, me = trained["api"], trained["me"]
    page = _page(browser, web_system)
    _sign_in(page, trained["joined"])
    page.goto("/home")
    train = page.get_by_role("button", name="Train and test the agent")
    page.wait_for_function("!document.querySelector('#train').disabled")
    # A new instruction, so the chain retrains (the same inputs would be the same job).
    page.get_by_label("New instruction").fill("stay in the middle of the road")
    page.get_by_role("button", name="Add", exact=True).click()
    page.locator('[data-list="instruction-used"] li').first.wait_for()
    train.click()
    job_id = page.wait_for_function(
        "sessionStorage.getItem('interpret.active-job')", timeout=60_000).json_value()
    with httpx.Client(base_url=api, headers=me) as client:
        train_events = [data for name, data in read_events(client, f"/jobs/{job_id}/events")
                        if name == "progress" and data.get("stage") == "train"
                        and "batch" in data]
    assert train_events, "no training progress"
    assert train_events[0]["batch"] == 1, train_events[:3]  # the bar moves from the first batch
    assert train_events[0]["batches"] == train_events[-1]["batch"] == 30
    chart = page.locator("#loss-chart")
    page.get_by_text(re.compile(r"Trained and tested")).wait_for(timeout=JOB_TIMEOUT_S * 1000)
    # Every step's bar (placed by the server's chain table) is full: the instruction was new,
    # so the chain restructured too.
    bars = page.eval_on_selector_all(".stage-bar", "bars => bars.map((bar) => [bar.dataset.step,"
                                     " bar.dataset.state, bar.querySelector('progress').value])")
    assert bars == [["restructure", "done", 1], ["train", "done", 1], ["test", "done", 1]], bars
    ticks = chart.locator("text").all_text_contents()
    assert "batch 1" in ticks and "30" in ticks and "batches" in ticks, ticks
    numbers = [float(t) for t in ticks if re.fullmatch(r"[0-9.e+-]+", t) and t != "30"]
    assert len(numbers) == 2 and numbers[0] >= numbers[1], ticks  # the highest, then the lowest
    assert chart.locator("polyline").count() == 1
    assert re.search(r"Training loss so far: \S+ at batch 30 of 30",
                     chart.get_attribute("aria-label") or "")
    page.screenshot(path=str(shots / "home-training-loss-scale.png"), full_page=True)
    assert_accessible(page)
    assert not page.js_errors, page.js_errors
    page.context.close()


# --- a server that stops answering ---------------------------------------------------------------


def _gateway(system: WebSystem) -> int:
    return next(i for i, child in enumerate(system.stack.children)
                if child.spec.name == "gateway")


def _wait_healthy(url: str, timeout_s: float = 120.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            if httpx.get(f"{url}/health", timeout=2).status_code == 200:
                return
        except httpx.TransportError:
            pass
        time.sleep(0.3)
    pytest.fail(f"the gateway did not come back within {timeout_s} s")


def test_a_gateway_that_stops_answering_gets_a_banner_and_loses_nothing(
        browser: Any, web_system: WebSystem, participant: dict[str, Any], shots: Path) -> None:
    api, me = participant["api"], participant["me"]
    page = _page(browser, web_system)
    _sign_in(page, participant["joined"])
    page.goto("/home")
    page.locator("#instruction-panel").wait_for()
    page.wait_for_function("document.body.dataset.teaching === 'open'")
    banner = page.get_by_text(BANNER)
    assert banner.count() == 0

    stack = web_system.stack
    index = _gateway(web_system)
    spec = stack.children[index].spec
    stack.release(stack.children[index])  # the real gateway process is gone
    try:
        text = f"brake before the hairpin {uuid.uuid4().hex[:4]}"
        page.get_by_label("New instruction").fill(text)
        page.get_by_role("button", name="Add", exact=True).click()
        banner.wait_for(state="visible", timeout=30_000)
        assert page.get_by_label("New instruction").input_value() == text  # nothing lost
        assert page.locator("[role=alert]", has_text=BANNER).count() == 1  # one banner
        page.wait_for_timeout(2500)  # a few retries later: still one banner
        assert page.locator("#server-banner").count() == 1
        page.screenshot(path=str(shots / "server-not-answering-banner.png"), full_page=True)
        assert_accessible(page)
    finally:
        stack.children[index] = stack.start(spec)
        _wait_healthy(web_system.url)

    # Back: the waiting request went through once, the banner is gone.
    page.locator('[data-list="instruction-used"] li', has_text=text).wait_for(timeout=60_000)
    banner.wait_for(state="hidden", timeout=30_000)
    stored = [item["text"] for item in httpx.get(f"{api}/instructions", headers=me).json()]
    assert stored.count(text) == 1, stored
    page.screenshot(path=str(shots / "server-answering-again.png"), full_page=True)
    assert not page.js_errors, page.js_errors
    page.context.close()


def test_a_job_followed_across_a_gateway_restart_still_ends_on_the_page(
        browser: Any, web_system: WebSystem, trained: dict[str, Any], shots: Path) -> None:
    """The progress stream breaks with the gateway; the page reconnects and shows the end."""
    page = _page(browser, web_system)
    _sign_in(page, trained["joined"])
    page.goto("/home")
    page.wait_for_function("!document.querySelector('#train').disabled")
    page.get_by_label("New instruction").fill("keep a steady speed")
    page.get_by_role("button", name="Add", exact=True).click()
    page.locator('[data-list="instruction-used"] li', has_text="keep a steady speed").wait_for()
    page.get_by_role("button", name="Train and test the agent").click()
    page.locator("#progress").wait_for(state="visible")
    stack = web_system.stack
    index = _gateway(web_system)
    spec = stack.children[index].spec
    stack.release(stack.children[index])
    try:
        page.get_by_text(BANNER).wait_for(state="visible", timeout=30_000)
    finally:
        stack.children[index] = stack.start(spec)
        _wait_healthy(web_system.url)
    page.get_by_text(re.compile(r"Trained and tested")).wait_for(timeout=JOB_TIMEOUT_S * 1000)
    assert page.get_by_text(BANNER).is_hidden()
    assert "Lost the progress stream" not in page.locator("#status").inner_text()
    assert not page.js_errors, page.js_errors
    page.context.close()
