"""The running compose stack (tests/deploy/conftest.py names it): every service healthy, and a
participant's whole round through the gateway — join, a scripted teacher's demonstration,
instructions, train and test — ending exactly once."""

from __future__ import annotations

import time
from typing import Any

import pytest

from interpretrt.carracing.start import NOMINAL_START
from interpretrt.carracing.teachers import drive_demonstration
from tests.deploy.stack import STARTED, containers, enrolled_participant
from tests.jobs.rest_client import Experimenter

pytestmark = pytest.mark.slow


def _health(container: Any) -> str:
    container.reload()
    return container.attrs["State"].get("Health", {}).get("Status", "none")


def test_every_service_is_running_and_healthy(docker_client: Any, experimenter: Experimenter,
                                             compose_project: str) -> None:
    # Workers check their health every 30 s: the first verdict comes up to that long after start.
    deadline = time.monotonic() + 240
    while True:
        states = {service: [_health(c) for c in containers(docker_client, compose_project,
                                                             service)]
                  for service in STARTED}
        if all(health == ["healthy"] * len(health) for health in states.values()):
            break
        assert time.monotonic() < deadline, f"not all healthy after 240 s: {states}"
        assert not any("unhealthy" in health for health in states.values()), states
        time.sleep(3)


def test_a_participant_teaches_trains_and_tests_through_the_gateway_once(
        docker_client: Any, experimenter: Experimenter) -> None:
    study = experimenter.create_study("compose: one participant's round")
    # A scripted teacher drives the study's track (seed 0), as the demo does.
    npz = drive_demonstration("shaky", 0, NOMINAL_START, seed=1, max_steps=400).to_npz()
    participant = enrolled_participant(experimenter, study["id"], 0, npz=npz)
    job = participant.train_and_test()
    done = participant.wait_job(job["id"], timeout_s=900)
    assert done["state"] == "succeeded", done.get("error")
    history = participant.history()
    assert [entry["policy_id"] for entry in history] == [done["result"]["policy_id"]]
    # Asked again, the finished job is the same one with the same result: it ended once.
    again = participant.job(job["id"]).json()
    assert again["state"] == "succeeded" and again["result"] == done["result"]
