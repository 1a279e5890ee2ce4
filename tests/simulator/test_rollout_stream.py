"""`POST /v1/rollouts/stream` over real HTTP to the uvicorn process: the drive arrives step by
step while it is computed, and its final trajectory is exactly the one `POST /v1/rollouts`
answers (a teacher in the service's process, an artefact in a sandbox child)."""

from __future__ import annotations

import base64
import json
import math
from typing import Any

import httpx

from tests.simulator.conftest import RunningSimulator

EXPERT = {"teacher": "expert"}
STATE = ("x", "y", "angle", "speed", "average_speed", "distance_to_centre", "road_angle")


def _stream(simulator: RunningSimulator, body: dict[str, Any]) -> tuple[list[dict[str, Any]],
                                                                         int]:
    """The lines of a streamed rollout, and how many reads of the body it took."""
    lines: list[dict[str, Any]] = []
    reads = 0
    with httpx.stream("POST", f"{simulator.base_url}/v1/rollouts/stream", json=body,
                      timeout=120) as response:
        assert response.status_code == 200, response.read()
        assert response.headers["content-type"].startswith("application/x-ndjson")
        buffer = b""
        for chunk in response.iter_raw():
            reads += 1
            buffer += chunk
            *complete, buffer = buffer.split(b"\n")
            lines.extend(json.loads(line) for line in complete if line)
    assert buffer == b"", "the stream ended inside a line"
    return lines, reads


def _check_steps(lines: list[dict[str, Any]], trajectory: dict[str, Any]) -> None:
    steps = [line for line in lines if line["type"] == "step"]
    assert [line["step"] for line in steps] == list(range(trajectory["steps"]))
    for line in steps:
        assert set(line) == {"type", "step", *STATE}
        assert all(math.isfinite(line[name]) for name in STATE)
    # Each streamed state is the trajectory's row of that step.
    for line in steps:
        i = line["step"]
        assert line["x"] == trajectory["pose"]["x"][i]
        assert line["y"] == trajectory["pose"]["y"][i]
        assert line["angle"] == trajectory["pose"]["angle"][i]
        assert line["speed"] == trajectory["speed"][i]
        assert line["road_angle"] == trajectory["readouts"]["angle"][i]
        assert line["average_speed"] == trajectory["readouts"]["average_speed"][i]


def test_a_teacher_drive_streams_every_step_then_the_same_trajectory(
        simulator: RunningSimulator) -> None:
    body = {"policy": EXPERT, "track_seed": 5, "start": {"fraction": 0.25, "speed": 30.0},
            "max_steps": 150}
    plain = httpx.post(f"{simulator.base_url}/v1/rollouts", json=body, timeout=60).json()
    lines, reads = _stream(simulator, body)
    assert lines[0] == {"type": "start", "max_steps": 150, "dt": 0.04}
    assert lines[-1]["type"] == "result"
    assert [line["type"] for line in lines[1:-1]] == ["step"] * 150
    assert lines[-1]["trajectory"] == plain  # the stored result is untouched by streaming
    _check_steps(lines, plain)
    assert reads > 2, "the steps arrived in one piece, not while the drive was computed"


def test_an_artefact_drive_streams_from_the_sandbox_with_the_same_result(
        simulator: RunningSimulator, mlp_artifact: bytes) -> None:
    policy = {"artifact": base64.b64encode(mlp_artifact).decode()}
    body = {"policy": policy, "track_seed": 3, "max_steps": 120, "noise": "low",
            "noise_seed": 4}
    plain = httpx.post(f"{simulator.base_url}/v1/rollouts", json=body, timeout=120).json()
    lines, _ = _stream(simulator, body)
    assert lines[-1] == {"type": "result", "trajectory": plain}
    _check_steps(lines, plain)


def test_a_request_wrong_before_the_drive_is_a_plain_422(simulator: RunningSimulator) -> None:
    url = f"{simulator.base_url}/v1/rollouts/stream"
    for body, field in (
            ({"policy": EXPERT, "track_seed": 5, "start": {"tile": 100_000}}, "start"),
            ({"policy": {"teacher": "nobody"}, "track_seed": 5}, "policy"),
            ({"policy": EXPERT, "track_seed": 5, "max_steps": 0}, "max_steps")):
        response = httpx.post(url, json=body, timeout=30)
        assert response.status_code == 422, response.text
        assert response.json()["error"]["details"][0]["loc"][1] == field


def test_a_failure_during_the_drive_ends_the_stream_with_the_error(
        simulator: RunningSimulator) -> None:
    broken = {"artifact": base64.b64encode(b"not an artefact").decode()}
    plain = httpx.post(f"{simulator.base_url}/v1/rollouts",
                       json={"policy": broken, "track_seed": 5}, timeout=60)
    assert plain.status_code == 422
    lines, _ = _stream(simulator, {"policy": broken, "track_seed": 5})
    assert [line["type"] for line in lines] == ["start", "error"]
    assert lines[-1]["status"] == 422
    assert lines[-1]["error"] == plain.json()["error"]


def test_a_client_that_leaves_early_leaves_the_service_answering(
        simulator: RunningSimulator) -> None:
    steps = 40
    body = {"policy": EXPERT, "track_seed": 5, "max_steps": 1000}
    with httpx.stream("POST", f"{simulator.base_url}/v1/rollouts/stream", json=body,
                      timeout=60) as response:
        next(response.iter_lines())
    after = httpx.post(f"{simulator.base_url}/v1/rollouts",
                       json={**body, "max_steps": steps}, timeout=60)
    assert after.status_code == 200 and after.json()["steps"] == steps
