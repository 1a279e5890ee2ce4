"""Issue #12 in a real headless Chromium against the real system: the strategy diagram (plain
words, grouped by instruction, hover text, no crossing arrows for the offline structures,
readable on a laptop), a misspelt instruction used and a non-instruction marked, and the history
(every test counted and shown, trial numbers, a scale that fits, the current and the handed-in
agent marked, up or down since the trial before).

A participant is taught through the REST API (one instruction per offline concept, a misspelt one
and one that is no instruction, a demonstration, five train-and-tests and two drives on "Watch the
agent"), then the pages are read in the browser. Screenshots go to var/screenshots/12-strategy/.
"""

from __future__ import annotations

import json
import re
import uuid
from pathlib import Path
from typing import Any

import httpx
import pytest

from interpretrt.gateway.strategy_plain import PARTS, origins_by_part
from interpretrt.restructurer.concepts import CONCEPTS
from interpretrt.restructurer.offline import OfflineRestructurer
from tests.support.factories import demonstration
from tests.web.axe import assert_accessible
from tests.web.conftest import skip_reason
from tests.web.system import EXPERIMENTER_KEY, WebSystem
from tests.web.teaching import wait_job

_REASON = skip_reason()
pytestmark = [pytest.mark.slow, pytest.mark.skipif(_REASON is not None, reason=_REASON or "")]

SHOTS = Path(__file__).resolve().parents[2] / "var" / "screenshots" / "12-strategy"
LAPTOP = {"width": 1280, "height": 800}
LAPTOP_13 = {"width": 1440, "height": 900}
BOSS = {"Authorization": f"Bearer {EXPERIMENTER_KEY}"}
ALL_CONCEPTS = [concept.examples[0] for concept in CONCEPTS]
MISSPELT = "slwo down befor the cruves"
NOT_AN_INSTRUCTION = "play some jazz on the radio"
WATCHED_START = {"tile": 20, "lateral_offset": 0.05, "speed": 30.0}
TRIALS = 5



@pytest.fixture(scope="module")
def taught(web_system: WebSystem) -> dict[str, Any]:
    api = web_system.url + "/api/v1"
    study = httpx.post(f"{api}/studies", headers=BOSS, json={
        "name": f"issue12-{uuid.uuid4().hex[:6]}", "min_tests": 4})
    study.raise_for_status()
    enrolled = httpx.post(f"{api}/studies/{study.json()['id']}/participants", headers=BOSS,
                          json={"label": "S01", "condition": "interpret"})
    enrolled.raise_for_status()
    joined = httpx.post(f"{api}/join", json={"join_code": enrolled.json()["join_code"]})
    joined.raise_for_status()
    me = {"Authorization": f"Bearer {joined.json()['token']}"}
    httpx.post(f"{api}/demonstrations", content=demonstration(60, seed=60).to_npz(),
               headers={**me, "Content-Type": "application/octet-stream"}).raise_for_status()
    for text in [*ALL_CONCEPTS, MISSPELT, NOT_AN_INSTRUCTION]:
        httpx.post(f"{api}/instructions", headers=me, json={"text": text}).raise_for_status()
    watched = []
    for trial in range(1, TRIALS + 1):
        if trial > 1:  # one more demonstration each time, so that the trials differ
            npz = demonstration(40 + 20 * trial, seed=trial).to_npz()
            httpx.post(f"{api}/demonstrations", content=npz,
                       headers={**me, "Content-Type": "application/octet-stream"},
                       ).raise_for_status()
        job = httpx.post(f"{api}/train-and-test", headers=me, json={})
        job.raise_for_status()
        wait_job(api, me, job.json()["id"])
        if trial in (3, TRIALS):  # "Watch the agent": a test from a start of one's own
            drive = httpx.post(f"{api}/rollouts", headers=me, timeout=300,
                               json={"start": WATCHED_START, "max_steps": 250})
            drive.raise_for_status()
            watched.append(drive.json())
    history = httpx.get(f"{api}/history", headers=me).json()
    assert len(history) == TRIALS
    return {"api": api, "me": me, "joined": joined.json(), "history": history,
            "watched": watched}


def _page(browser: Any, system: WebSystem, taught: dict[str, Any],
          viewport: dict[str, int] = LAPTOP) -> Any:
    context = browser.new_context(viewport=viewport, base_url=system.url)
    session = json.dumps(json.dumps(taught["joined"]))
    context.add_init_script(f"localStorage.setItem('interpret.participant', {session})")
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.js_errors = errors
    page.set_default_timeout(60_000)
    return page


def _points_of(instructions: list[str]) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """An offline structure and the strategy points the gateway would give it (part, origin,
    the instructions that asked for it), from the restructurer's own notes."""
    structure = OfflineRestructurer(use_embedding=False).restructure(instructions)
    present = {part.key for part in PARTS if f"self.{part.params[0]} = " in structure.code}
    asked, added = origins_by_part(structure.notes, present)
    points = [{"part": part.key, "instructions": asked.get(part.key, []),
               "origin": "instruction" if part.key in asked else
               "added" if part.key in added else "default"}
              for part in PARTS if part.key in present]
    policy = {"code": structure.code, "connections": structure.connections,
              "variables": structure.variables}
    return policy, points


def test_every_offline_structure_is_drawn_without_crossing_arrows(
        browser: Any, web_system: WebSystem, taught: dict[str, Any]) -> None:
    page = _page(browser, web_system, taught)
    try:
        page.goto("/strategy")
        page.locator("#diagram .node").first.wait_for()
        cases = {"no instructions": [], "all concepts": ALL_CONCEPTS,
                 **{text: [text] for text in ALL_CONCEPTS}}
        for name, instructions in cases.items():
            policy, points = _points_of(instructions)
            drawn = page.evaluate("""async ([policy, points]) => {
              const { structureGraph, bestLayout } = await import('/static/js/diagram.js');
              const placed = bestLayout(structureGraph(policy), points);
              return { crossings: placed.crossings, boxes: placed.boxes.length,
                       bands: placed.bands.map((b) => b.title) };
            }""", [policy, points])
            print(f"{name}: {drawn['boxes']} boxes in {len(drawn['bands'])} bands, "
                  f"{drawn['crossings']} crossing arrows")
            assert drawn["crossings"] == 0, (name, drawn)
            assert drawn["boxes"] >= 10, (name, drawn)
            for text in instructions:
                assert any(f"“{text}”" in title for title in drawn["bands"]), (text, drawn)
    finally:
        page.context.close()


def test_the_diagram_groups_plain_words_by_instruction(browser: Any, web_system: WebSystem,
                                                      taught: dict[str, Any]) -> None:
    SHOTS.mkdir(parents=True, exist_ok=True)
    for viewport, name in ((LAPTOP, "1280x800"), (LAPTOP_13, "1440x900")):
        page = _page(browser, web_system, taught, viewport)
        try:
            page.goto("/strategy")
            diagram = page.locator("#diagram")
            diagram.locator(".node").first.wait_for()
            assert diagram.get_attribute("data-crossings") == "0"
            bands = diagram.locator(".band-title").all_text_contents()
            for text in ALL_CONCEPTS + [MISSPELT]:
                assert any(f"“{text}”" in band for band in bands), (text, bands)
            assert not any(NOT_AN_INSTRUCTION in band for band in bands)
            labels = diagram.locator(".node text").all_text_contents()
            assert labels and not [t for t in labels if "_" in t], labels  # plain words
            hovers = diagram.locator(".node > title").all_text_contents()
            assert len(hovers) == diagram.locator(".node").count()
            assert all(len(h) > 20 for h in hovers), hovers
            # the boxes' 12 px text, as drawn at this window size
            px = page.evaluate("""() => {
              const svg = document.getElementById('diagram');
              const scale = svg.getBoundingClientRect().width / svg.viewBox.baseVal.width;
              return parseFloat(getComputedStyle(svg.querySelector('.node text')).fontSize) * scale;
            }""")
            print(f"diagram text at {name}: {px:.1f} px")
            assert px >= 10, f"the diagram's text is {px:.1f} px at {name}"
            overflow = page.evaluate("document.scrollingElement.scrollWidth - window.innerWidth")
            assert overflow <= 1
            unusable = page.locator("#unusable-list").inner_text()
            assert NOT_AN_INSTRUCTION in unusable and "slwo" not in unusable
            assert MISSPELT in page.locator("#instructions").inner_text()
            assert not page.js_errors, page.js_errors
            assert_accessible(page)
            diagram.screenshot(path=str(SHOTS / f"strategy-diagram-all-concepts-{name}.png"))
            page.screenshot(path=str(SHOTS / f"strategy-page-{name}.png"), full_page=True)
            page.locator("#diagram .node").first.hover()
            page.screenshot(path=str(SHOTS / f"strategy-diagram-hover-{name}.png"))
        finally:
            page.context.close()


def _history_state(page: Any) -> dict[str, Any]:
    return page.evaluate("""() => {
      const all = (selector) => [...document.querySelectorAll(selector)];
      const chart = '#history-chart ';
      return {
        items: all('#history > li').map((li) => li.getAttribute('aria-label')),
        count: document.getElementById('history-count').textContent,
        change: document.getElementById('history-change').textContent,
        trialNumbers: all(chart + '.trial-number').map((t) => t.textContent),
        ticks: all(chart + 'text.tick:not(.trial-number)').map((t) => Number(t.textContent)),
        watchedDots: all(chart + '.dot.watched').length,
        marks: all(chart + 'text.mark').map((t) => t.textContent),
      };
    }""")


def test_the_history_counts_and_shows_every_test(browser: Any, web_system: WebSystem,
                                                 taught: dict[str, Any]) -> None:
    SHOTS.mkdir(parents=True, exist_ok=True)
    api, me, history = taught["api"], taught["me"], taught["history"]
    tested = httpx.get(f"{api}/me", headers=me).json()["tested_count"]
    tests = TRIALS + len(taught["watched"])
    assert tested == tests  # the store counts the watched drives toward the minimum
    page = _page(browser, web_system, taught)
    try:
        page.goto("/home")
        page.locator("#history > li").nth(tests - 1).wait_for()
        state = _history_state(page)
        assert len(state["items"]) == tested, state
        assert [re.match(r"Test (\d+):", label).group(1) for label in state["items"]] == [
            str(n) for n in range(1, tests + 1)]
        watched = [label for label in state["items"] if "watched from" in label]
        assert len(watched) == 2 and all("tile 20" in label and "speed 30" in label
                                         for label in watched), watched
        assert "trial 3" in watched[0] and f"trial {TRIALS}" in watched[1]
        assert state["count"].startswith(f"{tests} tests: {TRIALS} after training, 2 watched")
        assert state["trialNumbers"] == [str(n) for n in range(1, TRIALS + 1)]
        assert state["watchedDots"] == 2
        assert state["marks"] == ["current"]
        assert "(current agent)" in state["items"][tests - 2]  # trial 5's drive after training
        scores = [e["nominal_eas"] for e in history] + [w["eas"] for w in taught["watched"]]
        top = max(state["ticks"])
        assert max(scores) <= top <= max(10.0, 1.5 * max(scores)), (scores, state["ticks"])
        last, before = history[-1]["nominal_eas"], history[-2]["nominal_eas"]
        word = "the same as" if abs(last - before) < 0.05 else "up" if last > before else "down"
        assert state["change"].startswith(f"Trial {TRIALS}: average speed {last:.1f}, {word}")
        assert state["change"].endswith(f"trial {TRIALS - 1}.")
        # the words for each direction (this run's trials may well all score the same)
        said = page.evaluate("""async () => {
          const { changeSince } = await import('/static/js/history.js');
          const trials = [41.2, null, 44.3, 44.32, 39.0].map((v) => ({ nominal_eas: v }));
          return [1, 2, 3, 4].map((i) => changeSince(trials, i));
        }""")
        assert said == ["", "up 3.1 since trial 1", "the same as trial 3",
                        "down 5.3 since trial 4"], said
        assert not page.js_errors, page.js_errors
        assert_accessible(page)
        page.locator("#history-chart").screenshot(path=str(SHOTS / "history-chart-5-trials.png"))

        # hand in trial 4, not the newest, as a participant does (a reload would go on to the
        # closing page: this study has no questionnaire)
        page.wait_for_function("!document.querySelector('#submit').disabled")
        page.get_by_label("Trial to hand in").select_option(str(history[3]["id"]))
        page.once("dialog", lambda dialog: dialog.accept())
        page.get_by_role("button", name="Submit the agent").click()
        page.get_by_text("Submitted. Thank you! You handed in Trial 4").wait_for()
        page.locator("#history-chart text.mark.submitted").wait_for()
        assert httpx.get(f"{api}/submission", headers=me).json()["trial"] == 4
        state = _history_state(page)
        assert state["marks"] == ["handed in"], state
        handed = [label for label in state["items"] if "handed in" in label]
        assert len(handed) == 1 and "trial 4, after training" in handed[0], handed
        assert not page.js_errors, page.js_errors
        assert_accessible(page)
        page.locator("#history-chart").screenshot(
            path=str(SHOTS / "history-chart-5-trials-one-submitted.png"))
        page.locator("#history").screenshot(
            path=str(SHOTS / "history-list-5-trials-one-submitted.png"))
        page.screenshot(path=str(SHOTS / "home-5-trials-one-submitted.png"), full_page=True)
    finally:
        page.context.close()
