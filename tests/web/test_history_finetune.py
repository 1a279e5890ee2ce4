"""The home page's history says which trials practised in the simulator after training
(InterPReT+) and what that changed, and which trials the trainer's learned-values check found
broken and why, in a real headless Chromium against the real system.

Three trials are written to the real store as the train-and-test chain writes them (a policy, its
test drive after training, a history entry): the first trained only, the second with the
trainer's fine-tuning sentences in its artefact, the third with the learned-values check's
findings. The page must mark only the second as practised and list its sentences under the
chart, folded away; mark only the third as broken and say why in a note that is not folded; and
keep the page accessible.
"""

from __future__ import annotations

import json
import uuid
from typing import Any

import httpx
import pytest

from interpretrt.store_api.client import StoreClient
from tests.web.axe import assert_accessible
from tests.web.conftest import skip_reason
from tests.web.system import EXPERIMENTER_KEY, WebSystem

_REASON = skip_reason()
pytestmark = [pytest.mark.slow, pytest.mark.skipif(_REASON is not None, reason=_REASON or "")]

BOSS = {"Authorization": f"Bearer {EXPERIMENTER_KEY}"}
SENTENCES = [
    "After learning from your drives it practised on your track in the simulator (25 short "
    "drives) and became faster there: average speed on those drives 58 \u2192 63, every number "
    "within 1.5 times what it learned from you.",
    "Practising on your track, it learned to take bends faster: corner speed 45 \u2192 64.",
]
FOUND = ["After this training the car no longer starts from standing: the demonstrations "
         "rarely show starting from rest."]


def _artifacts() -> tuple[bytes, bytes, bytes]:
    """A structure's artefact as trained, the same with the fine-tuning's sentences, and the
    same with the learned-values check's findings."""
    from interpretrt.policy.artifact import load_artifact, save_artifact
    from interpretrt.policy.training import prior_artifact
    from interpretrt.restructurer.offline import OfflineRestructurer

    code = OfflineRestructurer(use_embedding=False).restructure(
        ["stay in the middle of the road"]).code
    plain = prior_artifact(code)
    tuned = load_artifact(plain)
    tuned.sections = {**tuned.sections, "finetune": {
        "messages": SENTENCES, "changes": [], "score_before": 58.0, "score_after": 63.0}}
    flagged = load_artifact(plain)
    flagged.sections = {**flagged.sections,
                        "learned_check": {"ok": False, "messages": FOUND}}
    return plain, save_artifact(tuned), save_artifact(flagged)


def _participant(web_system: WebSystem) -> dict[str, Any]:
    api = web_system.url + "/api/v1"
    study = httpx.post(f"{api}/studies", headers=BOSS,
                       json={"name": f"plus-{uuid.uuid4().hex[:6]}", "min_tests": 0})
    study.raise_for_status()
    enrolled = httpx.post(f"{api}/studies/{study.json()['id']}/participants", headers=BOSS,
                          json={"label": "F01", "condition": "interpret"})
    enrolled.raise_for_status()
    joined = httpx.post(f"{api}/join", json={"join_code": enrolled.json()["join_code"]})
    joined.raise_for_status()
    settings = web_system.stack.settings
    store = StoreClient(f"http://127.0.0.1:{settings.store_port}",
                        settings.store_token.get_secret_value())
    try:
        me = enrolled.json()["id"]
        for weights, eas in zip(_artifacts(), (41.0, 47.5, 12.0), strict=True):
            policy = store.create_policy(me, {"kind": "structured", "code": "", "summary": ""},
                                         weights)
            rollout = store.create_rollout(policy.id, {"purpose": "train_and_test",
                                                       "track_seed": 0, "eas": eas})
            store.add_history(me, policy.id, nominal_eas=eas, rollout_id=rollout.id)
    finally:
        store.close()
    return joined.json()


def test_the_history_marks_practised_and_broken_trials_and_says_why(
        browser: Any, web_system: WebSystem) -> None:
    joined = _participant(web_system)
    context = browser.new_context(viewport={"width": 1280, "height": 800},
                                  base_url=web_system.url)
    session = json.dumps(json.dumps(joined))
    context.add_init_script(f"localStorage.setItem('interpret.participant', {session})")
    page = context.new_page()
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.set_default_timeout(60_000)
    try:
        page.goto("/home")
        page.locator("#history > li").nth(2).wait_for()
        labels = page.locator("#history > li").evaluate_all(
            "items => items.map((li) => li.getAttribute('aria-label'))")
        assert "practised in the simulator" not in labels[0], labels
        assert "trial 2, after training and practised in the simulator" in labels[1], labels
        items = page.locator("#history > li")
        assert items.nth(0).locator(".caption.practised").count() == 0
        assert items.nth(1).locator(".caption.practised").inner_text() == (
            "practised in the simulator")
        box = page.locator("#history-finetune")
        assert box.is_visible() and not box.evaluate("details => details.open")  # calm: folded
        box.get_by_text("What practising in the simulator changed").click()
        trials = box.locator(".notes-trial")
        assert trials.count() == 1 and trials.first.get_attribute("data-trial") == "2"
        assert trials.first.locator("li").all_inner_texts() == SENTENCES
        # the check's findings: only the third trial, said in a note that is not folded away
        assert [items.nth(i).locator(".caption.flagged").count() for i in range(3)] == [0, 0, 1]
        assert "training broke something" in labels[2] and "broke" not in labels[1], labels
        checks = page.locator("#history-checks")
        assert checks.is_visible()
        (found,) = checks.locator(".notes-trial").all()
        assert found.get_attribute("data-trial") == "3"
        assert found.locator("li").all_inner_texts() == FOUND
        assert_accessible(page)
        assert not errors, errors
    finally:
        context.close()
