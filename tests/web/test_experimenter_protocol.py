"""The experimenter page with the study protocol, in a real headless Chromium against the real
system: a study created through the form (the paper's protocol with the practice off, a bonus
rule and a consent text of its own; and a teaching-only one), a participant who consented,
answered the background survey, taught and trained (through the API), then the live view's
stages, the participant's record in its dialog (instructions, strategy, demonstrations with a
replay download, history, surveys, event log) and the exports in both formats."""

from __future__ import annotations

import csv
import io
import time
import uuid
import zipfile
from pathlib import Path
from typing import Any

import httpx
import pyarrow.parquet as pq
import pytest

from interpretrt.demonstration import Demonstration
from tests.support.factories import demonstration
from tests.web.axe import assert_accessible
from tests.web.conftest import skip_reason
from tests.web.system import EXPERIMENTER_KEY, WebSystem
from tests.web.test_experimenter_live import _download

_REASON = skip_reason()
pytestmark = [pytest.mark.slow, pytest.mark.skipif(_REASON is not None, reason=_REASON or "")]

BOSS = {"Authorization": f"Bearer {EXPERIMENTER_KEY}"}
BACKGROUND = {"age": 41, "gender": "man", "ai_experience": "minimal or none",
              "driving_games": "often"}
CONSENT = "You agree to teach a race car for forty minutes."


def _sign_in(page: Any) -> None:
    page.goto("/experimenter")
    page.get_by_role("textbox", name="Experimenter key").fill(EXPERIMENTER_KEY)
    page.get_by_role("button", name="Sign in").click()
    page.locator("#studies-panel").wait_for()


def _create(page: Any, name: str, *, teaching_only: bool = False,
            finetune: bool = False) -> None:
    if not page.locator("#new-study").evaluate("details => details.open"):
        page.get_by_text("Create a study").click()
    page.get_by_role("textbox", name="Name").fill(name)
    page.get_by_role("spinbutton", name="Tests before submitting").fill("0")
    if teaching_only:
        page.get_by_role("checkbox", name="Teaching only").check()
        assert page.locator("#protocol-fields").evaluate("f => f.disabled")
    else:
        page.get_by_role("checkbox", name="Practice before teaching").uncheck()
        page.get_by_role("combobox", name="Evaluation of the submitted agent").select_option(
            "quick")
        page.locator('input[name="bonus_maximum"]').fill("7")
        page.locator('input[name="bonus_speed_for_maximum"]').fill("60")
        page.get_by_role("textbox", name="Consent text").fill(CONSENT)
        switch = page.get_by_role("checkbox", name="InterPReT+")
        assert not switch.is_checked()  # off by default: the paper's conditions
        if finetune:
            switch.check()
    page.get_by_role("button", name="Create study").click()
    page.get_by_text(f"Created study “{name}”").wait_for()


def _study(api: str, name: str) -> dict[str, Any]:
    studies = httpx.get(f"{api}/studies", headers=BOSS).json()
    return next(s for s in studies if s["name"] == name)


def _teach(api: str, study_id: int) -> dict[str, Any]:
    """One participant through consent and the background survey to a trained agent, and one
    who never joins."""
    enrolled = httpx.post(f"{api}/studies/{study_id}/participants", headers=BOSS,
                          json={"label": "R01", "condition": "interpret"}).json()
    httpx.post(f"{api}/studies/{study_id}/participants", headers=BOSS,
               json={"label": "R02", "condition": "baseline"}).raise_for_status()
    token = httpx.post(f"{api}/join", json={"join_code": enrolled["join_code"]}).json()["token"]
    me = {"Authorization": f"Bearer {token}"}
    httpx.post(f"{api}/consent", headers=me, json={"agree": True}).raise_for_status()
    httpx.post(f"{api}/surveys/background", headers=me,
               json={"answers": BACKGROUND}).raise_for_status()
    demo = demonstration(60, seed=60)
    stored = httpx.post(f"{api}/demonstrations", content=demo.to_npz(),
                        headers={**me, "Content-Type": "application/octet-stream"})
    stored.raise_for_status()
    httpx.post(f"{api}/instructions", headers=me,
               json={"text": "keep to the middle of the road"}).raise_for_status()
    job = httpx.post(f"{api}/train-and-test", headers=me).json()
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline:
        state = httpx.get(f"{api}/jobs/{job['id']}", headers=me).json()["state"]
        if state in ("succeeded", "failed"):
            break
        time.sleep(1.0)
    assert state == "succeeded", state
    return {"id": enrolled["id"], "demo": demo, "demo_id": stored.json()["id"]}


def test_protocol_study_live_view_detail_and_exports(browser: Any, web_system: WebSystem,
                                                     screenshots: Path) -> None:
    api = web_system.url + "/api/v1"
    context = browser.new_context(viewport={"width": 1280, "height": 860},
                                  base_url=web_system.url)
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.set_default_timeout(60_000)
    try:
        _sign_in(page)
        plain, name = f"teach-{uuid.uuid4().hex[:6]}", f"protocol-{uuid.uuid4().hex[:6]}"
        _create(page, plain, teaching_only=True)
        assert _study(api, plain)["protocol"] is None
        _create(page, name)
        study = _study(api, name)
        protocol = study["protocol"]
        assert protocol["practice"]["required"] is False
        assert protocol["evaluation_profile"] == "quick" and protocol["consent_text"] == CONSENT
        assert (protocol["bonus"]["maximum"], protocol["bonus"]["speed_for_maximum"],
                protocol["bonus"]["base"]) == (7.0, 60.0, 15.0)  # the rest stays the paper's
        assert study["min_tests"] == 0 and protocol["debrief_text"]
        assert protocol["finetune"] is False
        tuned = f"tuned-{uuid.uuid4().hex[:6]}"
        _create(page, tuned, finetune=True)
        assert _study(api, tuned)["protocol"]["finetune"] is True
        page.get_by_role("combobox", name="Study").select_option(str(_study(api, tuned)["id"]))
        page.locator("#study-meta", has_text="InterPReT+ on").wait_for()
        taught = _teach(api, study["id"])

        page.get_by_role("combobox", name="Study").select_option(str(study["id"]))
        page.locator("#study-meta", has_text="InterPReT+ off").wait_for()
        assert "bonus up to $7" in page.locator("#study-meta").inner_text()
        row = page.locator("#participants tr[data-participant]", has_text="R01")
        row.locator('[data-col="stage"]', has_text="1 trial").wait_for()
        assert row.get_attribute("data-stage") == "teaching"
        absent = page.locator("#participants tr[data-participant]", has_text="R02")
        assert absent.locator('[data-col="stage"]').inner_text() == "consent form · not joined yet"
        assert_accessible(page)  # the live view, before any dialog

        row.get_by_role("button", name="Open R01").click()
        dialog = page.get_by_role("dialog")
        dialog.get_by_text("keep to the middle of the road").first.wait_for()
        assert "stage: teaching" in dialog.locator('[data-field="summary"]').inner_text()
        assert dialog.get_by_text("Current agent: agent").is_visible()
        for stage in ("consent form", "background survey"):
            assert dialog.get_by_role("cell", name=stage, exact=True).count() == 1
        assert "41" in dialog.locator("tr", has_text="How old are you?").inner_text()
        assert dialog.locator('tr[data-event="consent"]').count() == 1
        for kind in ("joined", "instruction_added", "demonstration_stored"):
            assert dialog.locator(f'tr[data-event="{kind}"]').count() >= 1, kind
        assert dialog.get_by_role("cell", name="Trial 1", exact=True).is_visible()
        _check_named(page)
        assert_accessible(page)  # with the participant's dialog open
        page.screenshot(path=str(screenshots / "experimenter-participant-detail.png"),
                        full_page=True)
        replay = _download(page, f"Replay demonstration {taught['demo_id']}")
        assert len(Demonstration.from_npz(replay)) == len(taught["demo"])
        page.keyboard.press("Escape")
        assert not dialog.is_visible()

        page.get_by_role("combobox", name="Table").select_option("surveys")
        rows = list(csv.DictReader(io.StringIO(_download(page, "Download CSV").decode())))
        answers = {r["question_id"]: r["answer"] for r in rows if r["entry"] == "answer"}
        assert answers["age"] == "41" and answers["gender"] == "man"
        page.get_by_role("combobox", name="Table").select_option("stages")
        stages = pq.read_table(io.BytesIO(_download(page, "Download Parquet"))).to_pylist()
        assert [s["stage"] for s in stages if s["participant_id"] == taught["id"]] == [
            "consent", "background", "teaching"]
        archive = zipfile.ZipFile(io.BytesIO(_download(page, "Analysis input (zip)")))
        assert sorted(archive.namelist()) == ["evaluation_runs.csv", "participants.csv",
                                              "trials.csv"]
        overflow = page.evaluate("document.scrollingElement.scrollWidth - window.innerWidth")
        assert overflow <= 1, f"the experimenter page is {overflow}px wider than the window"
        assert not errors, errors
    finally:
        context.close()


def _check_named(page: Any) -> None:
    """Every visible control in the page and the open dialog says what it does."""
    unnamed = page.evaluate("""() => [...document.querySelectorAll(
        'button, a[href], input, select, textarea')]
      .filter((e) => e.offsetParent !== null)
      .filter((e) => !((e.getAttribute('aria-label') || e.getAttribute('title') ||
        (e.labels && e.labels.length ? e.labels[0].textContent : '') || e.textContent ||
        e.getAttribute('placeholder') || '').trim()))
      .map((e) => e.outerHTML.slice(0, 120))""")
    assert not unnamed, unnamed
