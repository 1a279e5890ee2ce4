"""Instructions, demonstrations, policies, rollouts and evaluations through a real store process
on each backend: "not used" flags, logged deletion, binary round trips, and refusals that store
nothing."""

from __future__ import annotations

import json
import math
import uuid

import httpx
import numpy as np
import pytest

from interpretrt.demonstration import Demonstration
from interpretrt.store_api.client import TOKEN_HEADER, StoreClient
from interpretrt.store_api.errors import Conflict, InvalidInput, NotFound
from tests.store import payloads
from tests.store.servers import StoreServer


@pytest.fixture
def participant_id(client: StoreClient) -> int:
    study = client.create_study(f"teach-{uuid.uuid4().hex[:8]}")
    return client.create_participant(study.id, condition="interpret").id


# --- instructions ---------------------------------------------------------------------------


def test_instructions_keep_order_and_used_flags(client: StoreClient, participant_id: int) -> None:
    texts = ["slow down before turns", "stay   in the middle", "brake on sharp corners"]
    added = [client.add_instruction(participant_id, text) for text in texts]
    assert [i.position for i in added] == [0, 1, 2]
    assert added[1].text == "stay in the middle"  # whitespace collapsed
    client.set_instruction_used(added[0].id, False)
    assert [i.id for i in client.list_instructions(participant_id, used=True)] == [
        added[1].id, added[2].id]
    assert [i.id for i in client.list_instructions(participant_id, used=False)] == [added[0].id]
    reordered = client.reorder_instructions(participant_id, [added[2].id, added[0].id,
                                                             added[1].id])
    assert [i.position for i in reordered] == [0, 1, 2]
    assert [i.id for i in client.list_instructions(participant_id)] == [
        added[2].id, added[0].id, added[1].id]
    with pytest.raises(InvalidInput, match="exactly once"):
        client.reorder_instructions(participant_id, [added[0].id])


def test_bad_instruction_text_is_refused_and_nothing_stored(client: StoreClient,
                                                            server: StoreServer, token: str,
                                                            participant_id: int) -> None:
    url = f"{server.url}/participants/{participant_id}/instructions"
    for text, word in (("   ", "empty"), ("go " * 400, "characters"), (None, "text")):
        response = httpx.post(url, headers={TOKEN_HEADER: token}, json={"text": text})
        assert response.status_code == 422, response.text
        assert word in response.json()["error"]["message"]
    assert client.list_instructions(participant_id) == []


def test_baseline_participants_take_no_instructions(client: StoreClient) -> None:
    study = client.create_study(f"base-{uuid.uuid4().hex[:8]}")
    baseline = client.create_participant(study.id, condition="baseline")
    with pytest.raises(Conflict, match="baseline"):
        client.add_instruction(baseline.id, "go fast")
    assert client.list_instructions(baseline.id) == []


def test_deleting_an_instruction_is_logged(client: StoreClient, participant_id: int,
                                           server: StoreServer, token: str) -> None:
    kept = client.add_instruction(participant_id, "keep me")
    doomed = client.add_instruction(participant_id, "delete me")
    response = httpx.request("DELETE", f"{server.url}/instructions/{doomed.id}",
                             headers={TOKEN_HEADER: token}, json={})
    assert response.status_code == 422  # no actor: refused, nothing deleted
    assert len(client.list_instructions(participant_id)) == 2
    entry = client.delete_instruction(doomed.id, actor="dr-lee", reason="typed a phone number")
    assert (entry.actor, entry.action, entry.target_type, entry.target_id) == (
        "dr-lee", "delete", "instruction", str(doomed.id))
    assert entry.snapshot["text"] == "delete me"
    assert [i.id for i in client.list_instructions(participant_id)] == [kept.id]
    assert any(e.id == entry.id for e in client.audit_log())
    with pytest.raises(NotFound):
        client.delete_instruction(doomed.id, actor="dr-lee")


def test_editing_an_instruction_keeps_old_and_new_text_in_the_log(
        client: StoreClient, participant_id: int, server: StoreServer, token: str) -> None:
    first = client.add_instruction(participant_id, "slow down befor the curves")
    other = client.add_instruction(participant_id, "stay in the middle", used=False)
    edited = client.edit_instruction_text(first.id, "  slow down before   the curves ")
    assert (edited.id, edited.text, edited.position, edited.used) == (
        first.id, "slow down before the curves", 0, True)
    assert client.edit_instruction_text(first.id, "slow down before the curves") == edited
    events = [e for e in client.list_events(participant_id) if e.kind == "instruction_edited"]
    assert [(e.detail["old_text"], e.detail["new_text"]) for e in events] == [
        ("slow down befor the curves", "slow down before the curves")]  # a no-op logs nothing
    url = f"{server.url}/instructions/{other.id}/text"
    for text in ("   ", "go " * 400):
        response = httpx.patch(url, headers={TOKEN_HEADER: token}, json={"text": text})
        assert response.status_code == 422, response.text
    assert client.list_instructions(participant_id, used=False)[0].text == "stay in the middle"
    with pytest.raises(NotFound):
        client.edit_instruction_text(10**9, "go")


def test_a_participant_deleting_an_instruction_is_audited_and_logged(
        client: StoreClient, participant_id: int) -> None:
    doomed = client.add_instruction(participant_id, "fly to the moon")
    actor = f"participant:{participant_id}"
    entry = client.delete_instruction(doomed.id, actor=actor)
    assert (entry.actor, entry.snapshot["text"]) == (actor, "fly to the moon")
    (event,) = [e for e in client.list_events(participant_id) if e.kind == "instruction_deleted"]
    assert event.detail == {"instruction_id": doomed.id, "text": "fly to the moon",
                            "actor": actor}


# --- demonstrations -------------------------------------------------------------------------


def test_demonstration_round_trip(client: StoreClient, participant_id: int) -> None:
    demo = payloads.demonstration(steps=60, track_seed=123, source="teacher:expert")
    npz = demo.to_npz()
    stored = client.add_demonstration(participant_id, npz, thumbnail=payloads.png())
    assert (stored.track_seed, stored.length, stored.source, stored.used) == (
        123, 60, "teacher:expert", True)
    assert stored.start["tile"] == 3 and stored.has_thumbnail
    back = Demonstration.from_npz(client.demonstration_npz(stored.id))
    np.testing.assert_array_equal(back.actions, demo.actions)
    np.testing.assert_array_equal(back.tiles, demo.tiles)
    assert client.demonstration_thumbnail(stored.id) == payloads.png()


def test_demonstration_used_flag_and_thumbnail_later(client: StoreClient,
                                                     participant_id: int) -> None:
    first = client.add_demonstration(participant_id, payloads.demonstration().to_npz())
    second = client.add_demonstration(participant_id, payloads.demonstration(steps=20).to_npz(),
                                      used=False)
    assert not second.used and not first.has_thumbnail
    with pytest.raises(NotFound, match="no thumbnail"):
        client.demonstration_thumbnail(first.id)
    client.set_demonstration_used(first.id, False)
    client.set_demonstration_used(second.id, True)
    assert [d.id for d in client.list_demonstrations(participant_id, used=True)] == [second.id]
    assert [d.id for d in client.list_demonstrations(participant_id, used=False)] == [first.id]
    image = payloads.png(8, 8)
    assert client.set_demonstration_thumbnail(first.id, image).has_thumbnail
    assert client.demonstration_thumbnail(first.id) == image


@pytest.mark.parametrize(("make", "word"), [
    (payloads.nan_demonstration_npz, "non-finite"),
    (payloads.misshaped_demonstration_npz, "shape"),
    (lambda: b"these bytes are not an npz archive", "npz"),
])
def test_broken_demonstrations_are_refused(client: StoreClient, participant_id: int,
                                           make: object, word: str) -> None:
    with pytest.raises(InvalidInput, match=word) as refused:
        client.add_demonstration(participant_id, make())  # type: ignore[operator]
    assert refused.value.code == "invalid_demonstration"
    assert client.list_demonstrations(participant_id) == []


def test_bad_thumbnail_refuses_the_whole_upload(client: StoreClient, participant_id: int) -> None:
    with pytest.raises(InvalidInput, match="PNG"):
        client.add_demonstration(participant_id, payloads.demonstration().to_npz(),
                                 thumbnail=b"GIF89a not a png at all......................")
    assert client.list_demonstrations(participant_id) == []


def test_deleting_a_demonstration_is_logged(client: StoreClient, participant_id: int) -> None:
    stored = client.add_demonstration(participant_id, payloads.demonstration().to_npz())
    entry = client.delete_demonstration(stored.id, actor="dr-lee", reason="drove the wrong way")
    assert entry.target_type == "demonstration" and entry.snapshot["sha256"] == stored.sha256
    with pytest.raises(NotFound):
        client.get_demonstration(stored.id)
    assert client.list_demonstrations(participant_id) == []


# --- policies, rollouts, evaluations --------------------------------------------------------


def _policy_meta(client: StoreClient, participant_id: int) -> dict[str, object]:
    instruction = client.add_instruction(participant_id, "slow down before turns")
    demo = client.add_demonstration(participant_id, payloads.demonstration().to_npz())
    return {"kind": "structured", "instructions": [{"id": instruction.id,
                                                     "text": instruction.text}],
            "demonstration_ids": [demo.id], "variables": "speed", "description": "It slows.",
            "connections": "w_speed (negatively correlated)", "code": "class Policy: ...",
            "summary": "Slows to 30 before turns.", "loss_curve": [0.5, 0.1, 0.02]}


def test_policy_round_trip_and_snapshot(client: StoreClient, participant_id: int) -> None:
    meta = _policy_meta(client, participant_id)
    weights = payloads.weights("structured")
    policy = client.create_policy(participant_id, meta, weights)
    assert policy.kind == "structured" and policy.weights_bytes == len(weights)
    assert policy.instructions == meta["instructions"] and policy.loss_curve == [0.5, 0.1, 0.02]
    assert client.policy_weights(policy.id) == weights
    # The snapshot survives a change of the flags.
    client.set_instruction_used(policy.instructions[0]["id"], False)
    assert client.get_policy(policy.id).instructions == meta["instructions"]
    assert client.update_policy(policy.id, nominal_eas=38.25).nominal_eas == 38.25
    assert client.get_agent(participant_id).current_policy_id == policy.id
    assert [p.id for p in client.list_policies(participant_id)] == [policy.id]


def test_bad_policies_are_refused_and_nothing_stored(client: StoreClient, server: StoreServer,
                                                     token: str, participant_id: int) -> None:
    meta = _policy_meta(client, participant_id)
    url = f"{server.url}/participants/{participant_id}/policies"
    cases = [
        ({**meta, "loss_curve": [0.1, math.nan]}, payloads.weights("structured"), "finite"),
        ({**meta, "demonstration_ids": [10**9]}, payloads.weights("structured"), "demonstration"),
        ({**meta, "kind": "mlp"}, payloads.weights("structured"), "kind"),
        (meta, payloads.weights("structured", value=math.nan), "NaN"),
        (meta, b"not safetensors", "safetensors"),
        ({**meta, "colour": "red"}, payloads.weights("structured"), "colour"),
    ]
    for body, weights, word in cases:
        response = httpx.post(url, headers={TOKEN_HEADER: token},
                              data={"meta": json.dumps(body)},
                              files={"weights": ("w.safetensors", weights)})
        assert response.status_code == 422, (word, response.text)
        assert word in response.json()["error"]["message"], response.text
    assert client.list_policies(participant_id) == []


def test_rollouts_keep_trajectories_and_count_tests(client: StoreClient, server: StoreServer,
                                                    token: str, participant_id: int) -> None:
    policy = client.create_policy(participant_id, {"kind": "mlp"}, payloads.weights())
    trajectory = payloads.demonstration(steps=15).to_npz()
    rollout = client.create_rollout(
        policy.id, {"purpose": "test", "track_seed": 9,
                    "start": {"tile": 10, "speed": 20.0},
                    "metrics": {"eas": 44.0, "progress": 1000, "completed": True}, "eas": 44.0},
        trajectory=trajectory, thumbnail=payloads.png())
    assert rollout.has_trajectory and rollout.has_thumbnail and rollout.participant_id == \
        participant_id
    assert client.rollout_trajectory(rollout.id) == trajectory
    assert client.get_participant(participant_id).tested_count == 1
    assert [r.id for r in client.list_rollouts(policy.id)] == [rollout.id]
    with pytest.raises(InvalidInput, match="npz"):
        client.create_rollout(policy.id, {"purpose": "test", "track_seed": 9},
                              trajectory=b"plain bytes")
    meta = json.dumps({"purpose": "test", "track_seed": 9, "metrics": {"eas": math.nan}})
    response = httpx.post(f"{server.url}/policies/{policy.id}/rollouts",
                          headers={TOKEN_HEADER: token}, data={"meta": meta})
    assert response.status_code == 422 and "NaN" in response.json()["error"]["message"]
    assert client.get_participant(participant_id).tested_count == 1


def test_evaluations(client: StoreClient, participant_id: int) -> None:
    policy = client.create_policy(participant_id, {"kind": "mlp"}, payloads.weights())
    results = [{"condition": "unseen_tracks", "track_seed": s, "eas": 30.0 + s} for s in range(5)]
    evaluation = client.create_evaluation(policy.id, {
        "suite": "paper", "summary": {"unseen_tracks": {"mean_eas": 32.0}}, "results": results})
    assert client.get_evaluation(evaluation.id).results == results
    assert [e.id for e in client.list_evaluations(policy.id)] == [evaluation.id]
    with pytest.raises(NotFound):
        client.create_evaluation(policy.id + 10_000, {"suite": "paper"})
