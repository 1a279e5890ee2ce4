"""The simulator's REST routes, over real HTTP to the uvicorn process."""

from __future__ import annotations

import base64

import httpx
import pytest

from tests.simulator.conftest import RunningSimulator

EXPERT = {"teacher": "expert"}


def _field(response: httpx.Response) -> list[str]:
    """The `loc` of the first validation error (the one error envelope of every service)."""
    assert response.status_code == 422, response.text
    error = response.json()["error"]
    assert error["code"] == "invalid_request" and error["message"]
    return [str(part) for part in error["details"][0]["loc"]]


def test_health(simulator: RunningSimulator) -> None:
    body = httpx.get(f"{simulator.base_url}/health").json()
    assert body["status"] == "ok" and body["protocol"] == 1


def test_track_geometry(simulator: RunningSimulator) -> None:
    track = httpx.get(f"{simulator.base_url}/v1/tracks/5").json()
    assert track["track_seed"] == 5
    assert len(track["tiles"]) == len(track["centre_line"]) == len(track["border"])
    assert track["bounds"]["min_x"] < track["bounds"]["max_x"]
    assert httpx.get(f"{simulator.base_url}/v1/tracks/5").json() == track
    assert _field(httpx.get(f"{simulator.base_url}/v1/tracks/-3")) == ["path", "seed"]
    assert _field(httpx.get(f"{simulator.base_url}/v1/tracks/abc")) == ["path", "seed"]


def test_rollout_returns_a_replayable_trajectory(simulator: RunningSimulator) -> None:
    body = {"policy": EXPERT, "track_seed": 5, "start": {"fraction": 0.25, "speed": 30.0},
            "max_steps": 60}
    trajectory = httpx.post(f"{simulator.base_url}/v1/rollouts", json=body, timeout=30).json()
    assert trajectory["steps"] == 60 and trajectory["metrics"]["steps"] == 60
    assert len(trajectory["pose"]["x"]) == len(trajectory["actions"]["steer"]) == 60
    assert trajectory["start"]["fraction"] == 0.25
    assert trajectory["metrics"]["progress"] > 0


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"track_seed": -1}, ["body", "track_seed"]),
        ({"start": {"lateral_offset": 9}}, ["body", "start"]),
        ({"start": {"tile": 100_000}}, ["body", "start"]),
        ({"policy": {"teacher": "nobody"}}, ["body", "policy", "teacher"]),
        ({"policy": {}}, ["body", "policy"]),
        ({"noise": "medium"}, ["body", "noise"]),
        ({"max_steps": 5000}, ["body", "max_steps"]),
    ],
)
def test_bad_rollout_requests_name_the_field(
    simulator: RunningSimulator, change: dict, field: list[str]
) -> None:
    body = {"policy": EXPERT, "track_seed": 5, "max_steps": 10, **change}
    response = httpx.post(f"{simulator.base_url}/v1/rollouts", json=body, timeout=30)
    assert _field(response)[: len(field)] == field
    assert response.json()["error"]["details"][0]["msg"]


def test_unknown_demonstration_is_404(simulator: RunningSimulator) -> None:
    for name in ("0" * 32, "..%2Fsecrets", "abc"):
        assert httpx.get(f"{simulator.base_url}/v1/demonstrations/{name}").status_code == 404


@pytest.mark.slow
def test_evaluation_quick_profile(simulator: RunningSimulator) -> None:
    body = {"policy": EXPERT, "train_seed": 5, "profile": "quick"}
    result = httpx.post(f"{simulator.base_url}/v1/evaluations", json=body, timeout=120).json()
    conditions = [row["condition"] for row in result["summary"]]
    assert conditions == ["nominal", "unseen", "edge", "noise_low", "noise_high"]
    assert len(result["runs"]) == sum(row["n"] for row in result["summary"])
    assert {"eas", "tiles", "time_s", "completed", "off_track_s"} <= set(result["runs"][0])
    bad = httpx.post(f"{simulator.base_url}/v1/evaluations",
                     json={**body, "profile": "huge"}, timeout=30)
    assert _field(bad) == ["body", "profile"]


@pytest.mark.slow
def test_rollout_and_evaluation_of_a_policy_artefact(
    simulator: RunningSimulator, mlp_artifact: bytes
) -> None:
    policy = {"artifact": base64.b64encode(mlp_artifact).decode()}
    body = {"policy": policy, "track_seed": 3, "max_steps": 40}
    trajectory = httpx.post(f"{simulator.base_url}/v1/rollouts", json=body, timeout=60).json()
    assert trajectory["steps"] == 40 and len(trajectory["actions"]["steer"]) == 40
    broken = {"policy": {"artifact": base64.b64encode(b"not an artefact").decode()},
              "track_seed": 3, "max_steps": 5}
    response = httpx.post(f"{simulator.base_url}/v1/rollouts", json=broken, timeout=60)
    assert _field(response) == ["body", "policy"]
    assert httpx.post(f"{simulator.base_url}/v1/rollouts", timeout=10, json={
        **broken, "policy": {"artifact": "%%%"}}).status_code == 422


@pytest.mark.parametrize(("change", "field"), [
    ({"track_seed": 2**31}, "track_seed"), ({"track_seed": 2**63}, "track_seed"),
    ({"noise_seed": 2**63}, "noise_seed"), ({"start": {"tile": 2**63}}, "start"),
    ({"start": {"speed": 10**400}}, "start"), ({"start": {"tile": -1}}, "start"),
    ({"max_steps": 2**63}, "max_steps"),
])
def test_numbers_beyond_their_range_are_422(simulator: RunningSimulator, change: dict,
                                            field: str) -> None:
    body = {"policy": EXPERT, "track_seed": 5, "max_steps": 5, **change}
    response = httpx.post(f"{simulator.base_url}/v1/rollouts", json=body, timeout=60.0)
    assert _field(response) == ["body", field]
    for seed in (2**31, 2**63):
        assert _field(httpx.get(f"{simulator.base_url}/v1/tracks/{seed}")) == ["path", "seed"]
