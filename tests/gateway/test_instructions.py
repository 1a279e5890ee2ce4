"""The instruction lifecycle (add, move, reorder, remove = not used, experimenter deletion) and
the baseline condition's refusals."""

from __future__ import annotations

import httpx

from tests.gateway.conftest import ParticipantFactory


def _texts(client: httpx.Client, used: bool | None = None) -> list[str]:
    params = {} if used is None else {"used": str(used).lower()}
    items = client.get("/instructions", params=params).json()
    return [item["text"] for item in sorted(items, key=lambda item: item["position"])]


def test_instruction_lifecycle(participants: ParticipantFactory) -> None:
    client = participants("interpret")
    ids = []
    for text in ("stay in the middle", "slow down before turns", "go   faster  "):
        response = client.post("/instructions", json={"text": text})
        assert response.status_code == 201, response.text
        ids.append(response.json()["id"])
    assert _texts(client) == ["stay in the middle", "slow down before turns", "go faster"]

    moved = client.patch(f"/instructions/{ids[2]}", json={"position": 0})
    assert moved.status_code == 200 and moved.json()["position"] == 0
    assert _texts(client) == ["go faster", "stay in the middle", "slow down before turns"]

    removed = client.delete(f"/instructions/{ids[2]}")
    assert removed.status_code == 200 and removed.json()["used"] is False
    assert _texts(client, used=True) == ["stay in the middle", "slow down before turns"]
    assert _texts(client, used=False) == ["go faster"]

    back = client.patch(f"/instructions/{ids[2]}", json={"used": True, "position": 2})
    assert back.json()["used"] is True
    assert _texts(client) == ["stay in the middle", "slow down before turns", "go faster"]


def test_bad_instructions_are_refused_with_nothing_stored(participants: ParticipantFactory) -> None:
    client = participants("interpret")
    cases = [({"text": ""}, "empty"), ({"text": "   \n\t "}, "empty"),
             ({"text": "turn " * 200}, "characters"), ({"txt": "typo"}, "text"),
             ({"text": "ok", "colour": "red"}, "colour"), ({"text": 42}, "text")]
    for body, needle in cases:
        response = client.post("/instructions", json=body)
        assert response.status_code == 422, (body, response.text)
        assert needle in response.json()["error"]["message"], response.text
    assert client.get("/instructions").json() == []


def test_move_needs_something_to_do(participants: ParticipantFactory) -> None:
    client = participants("interpret")
    item = client.post("/instructions", json={"text": "brake early"}).json()
    assert client.patch(f"/instructions/{item['id']}", json={}).status_code == 422
    assert client.patch(f"/instructions/{item['id']}", json={"position": -1}).status_code == 422


def test_experimenter_deletion_is_logged(participants: ParticipantFactory,
                                         experimenter: httpx.Client) -> None:
    client = participants("interpret")
    item = client.post("/instructions", json={"text": "my phone number is 555"}).json()
    refused = experimenter.request("DELETE", f"/admin/instructions/{item['id']}", json={})
    assert refused.status_code == 422  # a deletion needs a reason
    deleted = experimenter.request("DELETE", f"/admin/instructions/{item['id']}",
                                   json={"reason": "personal data"})
    assert deleted.status_code == 200, deleted.text
    assert client.get("/instructions").json() == []
    audit = experimenter.get("/admin/audit").json()
    assert any(entry["target_id"] == str(item["id"]) and entry["reason"] == "personal data"
               for entry in audit)


def test_baseline_condition_has_no_instructions_and_no_strategy(
        participants: ParticipantFactory) -> None:
    client = participants("baseline")
    for method, path, body in [("GET", "/instructions", None),
                               ("POST", "/instructions", {"text": "go fast"}),
                               ("PATCH", "/instructions/1", {"used": False}),
                               ("DELETE", "/instructions/1", None),
                               ("GET", "/strategy", None)]:
        response = client.request(method, path, json=body)
        assert response.status_code == 403, (method, path, response.text)
        error = response.json()["error"]
        assert error["code"] == "not_in_condition" and "baseline" in error["message"]
    assert client.get("/demonstrations").status_code == 200  # the rest is the same


def test_a_duplicate_is_refused_at_its_field(participants: ParticipantFactory) -> None:
    client = participants("interpret")
    first = client.post("/instructions", json={"text": "Stay in the middle"}).json()
    for text in ("stay in the middle", "  STAY  in the   middle "):
        response = client.post("/instructions", json={"text": text})
        assert response.status_code == 409, response.text
        error = response.json()["error"]
        assert error["code"] == "duplicate_instruction" and error["details"]["field"] == "text"
        assert "already have this instruction" in error["message"]
    other = client.post("/instructions", json={"text": "slow down before turns"}).json()
    clash = client.patch(f"/instructions/{other['id']}/text", json={"text": "stay in THE middle"})
    assert clash.status_code == 409, clash.text
    assert _texts(client) == ["Stay in the middle", "slow down before turns"]
    # a new case of its own wording is no duplicate of itself
    same = client.patch(f"/instructions/{first['id']}/text", json={"text": "stay in the middle"})
    assert same.status_code == 200 and same.json()["text"] == "stay in the middle"


def test_edit_and_delete_keep_a_trace(participants: ParticipantFactory,
                                      experimenter: httpx.Client) -> None:
    client = participants("interpret")
    item = client.post("/instructions", json={"text": "slow down befor the curves"}).json()
    doomed = client.post("/instructions", json={"text": "fly to the moon"}).json()
    edited = client.patch(f"/instructions/{item['id']}/text",
                          json={"text": "slow down before the curves"})
    assert edited.status_code == 200, edited.text
    assert (edited.json()["id"], edited.json()["position"]) == (item["id"], item["position"])
    assert client.patch(f"/instructions/{item['id']}/text", json={"text": " "}).status_code == 422
    deleted = client.delete(f"/instructions/{doomed['id']}", params={"permanently": "true"})
    assert deleted.status_code == 200 and deleted.json()["text"] == "fly to the moon"
    assert _texts(client) == ["slow down before the curves"]
    assert client.delete(f"/instructions/{doomed['id']}").status_code == 404
    statuses = client.get("/instructions/status").json()
    assert [(s["text"], s["status"]) for s in statuses] == [
        ("slow down before the curves", "waiting")]  # not read until the next train-and-test
    me = client.get("/me").json()
    audit = experimenter.get("/admin/audit").json()
    assert any(entry["target_id"] == str(doomed["id"])
               and entry["actor"] == f"participant:{me['participant_id']}"
               and entry["snapshot"]["text"] == "fly to the moon" for entry in audit), audit
