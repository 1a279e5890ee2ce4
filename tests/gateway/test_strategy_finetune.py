"""The strategy page and the history say what fine-tuning in the simulator changed (InterPReT+), in
the words the trainer stored: through the real gateway and store, for a policy really fine-tuned
here."""

from __future__ import annotations

import pytest

from interpretrt.store_api.client import StoreClient
from tests.gateway.conftest import STORE_TOKEN, ParticipantFactory, System

pytestmark = pytest.mark.slow
INSTRUCTIONS = ["stay in the middle of the road", "slow down before sharp corners",
                "go fast on the straights"]


def _finetuned_artifact() -> tuple[bytes, dict]:
    """The offline structure told to crawl (both speeds of its plan at 60-70 %), fine-tuned."""
    from interpretrt.carracing.start import StartConfig
    from interpretrt.policy.artifact import load_artifact, save_artifact
    from interpretrt.policy.finetune import FinetuneConfig, finetune
    from interpretrt.policy.sandbox import warm_up
    from interpretrt.policy.training import prior_artifact
    from interpretrt.restructurer.offline import OfflineRestructurer

    warm_up()
    structure = OfflineRestructurer().restructure(INSTRUCTIONS)
    sections = {"description": structure.description, "connections": structure.connections}
    detuned = load_artifact(prior_artifact(structure.code, sections))
    for name, factor in (("v_straight", 0.6), ("v_corner", 0.7)):
        detuned.weights[f"core.{name}"] = detuned.weights[f"core.{name}"] * factor
        detuned.learned_params[name] = detuned.weights[f"core.{name}"].tolist()
    result = finetune(save_artifact(detuned), 0,
                      [StartConfig(speed=40.0), StartConfig(fraction=0.5, speed=0.0)],
                      FinetuneConfig(budget_s=60.0, max_evaluations=17, popsize=8))
    assert result.improved, result.to_dict()
    return result.artifact, result.to_dict()


@pytest.fixture(scope="module")
def finetuned() -> tuple[bytes, dict]:
    return _finetuned_artifact()


def test_the_strategy_shows_what_fine_tuning_changed(system: System,
                                                     participants: ParticipantFactory,
                                                     finetuned: tuple[bytes, dict]) -> None:
    artifact, tuned = finetuned
    client = participants("interpret")
    store = StoreClient(system.env["INTERPRET_STORE_URL"], STORE_TOKEN)
    try:
        store.create_policy(client.participant_id,  # type: ignore[attr-defined]
                            {"kind": "structured", "code": "", "summary": ""}, artifact)
    finally:
        store.close()
    response = client.get("/strategy")
    assert response.status_code == 200, response.text
    body = response.json()
    general = body["general_warnings"]
    # the overall sentence and the largest changes, in the trainer's words, in its order
    assert tuned["messages"] and all(text in general for text in tuned["messages"])
    assert general[0].startswith("After learning from your drives it practised on your track")
    assert any("\u2192" in text and text.startswith("Practising on your track, it learned to")
               for text in general)
    # the technical version has each number before and after
    (note,) = [w for w in body["warnings"] if w.startswith("Fine-tuned in the simulator")]
    assert all(change["label"] in note for change in tuned["changes"])
    # the points read the fine-tuned values: the straight speed it now aims for
    after = next(c for c in tuned["changes"] if c["name"] == "v_straight") if any(
        c["name"] == "v_straight" for c in tuned["changes"]) else None
    if after is not None:
        assert any(f"aims for {round(after['after'] * 100)} on straights" in point["text"]
                   for point in body["points"])


def test_the_history_carries_each_trials_fine_tuning_sentences(
        system: System, participants: ParticipantFactory,
        finetuned: tuple[bytes, dict]) -> None:
    from interpretrt.policy.training import prior_artifact
    from interpretrt.restructurer.offline import OfflineRestructurer

    artifact, tuned = finetuned
    plain = prior_artifact(OfflineRestructurer().restructure(INSTRUCTIONS).code)
    client, baseline = participants("interpret"), participants("baseline")
    store = StoreClient(system.env["INTERPRET_STORE_URL"], STORE_TOKEN)
    try:
        me = client.participant_id  # type: ignore[attr-defined]
        for weights, eas in ((plain, 40.0), (artifact, 47.0), (plain, 30.0)):
            policy = store.create_policy(me, {"kind": "structured", "code": "", "summary": ""},
                                         weights)
            store.add_history(me, policy.id, nominal_eas=eas)
        # a baseline participant's agents are never fine-tuned: their artefacts are not read
        # (even one that carries the sentences)
        other = baseline.participant_id  # type: ignore[attr-defined]
        policy = store.create_policy(other, {"kind": "structured", "code": "", "summary": ""},
                                     artifact)
        store.add_history(other, policy.id, nominal_eas=20.0)
    finally:
        store.close()
    response = client.get("/history")
    assert response.status_code == 200, response.text
    entries = response.json()
    assert [e["nominal_eas"] for e in entries] == [40.0, 47.0, 30.0]
    assert entries[0]["finetune"] == [] and entries[2]["finetune"] == []  # trained only
    assert entries[1]["finetune"] == tuned["messages"]
    assert entries[1]["finetune"][0].startswith("After learning from your drives it practised")
    again = client.get("/history").json()  # from the gateway's memory the second time
    assert [e["finetune"] for e in again] == [e["finetune"] for e in entries]
    (theirs,) = baseline.get("/history").json()
    assert theirs["finetune"] == []


def test_the_history_says_what_the_learned_values_check_found(
        system: System, participants: ParticipantFactory) -> None:
    from interpretrt.policy.artifact import load_artifact, save_artifact
    from interpretrt.policy.training import prior_artifact
    from interpretrt.restructurer.offline import OfflineRestructurer

    plain = prior_artifact(OfflineRestructurer().restructure(INSTRUCTIONS).code)
    flagged = load_artifact(plain)
    found = ["After this training the car no longer starts from standing: the demonstrations "
             "rarely show starting from rest."]
    flagged.sections = {**flagged.sections,
                        "learned_check": {"ok": False, "messages": found}}
    client = participants("interpret")
    store = StoreClient(system.env["INTERPRET_STORE_URL"], STORE_TOKEN)
    try:
        me = client.participant_id  # type: ignore[attr-defined]
        for weights, eas in ((plain, 40.0), (save_artifact(flagged), 3.0)):
            policy = store.create_policy(me, {"kind": "structured", "code": "", "summary": ""},
                                         weights)
            store.add_history(me, policy.id, nominal_eas=eas)
    finally:
        store.close()
    entries = client.get("/history").json()
    assert [e["learned_check"] for e in entries] == [[], found]
    assert [e["finetune"] for e in entries] == [[], []]
