"""Fault injection on a running compose stack, with the `docker` SDK.

The stack is the one tests/deploy/conftest.py names (`make test-deploy` starts it); without one
these skip and say so. The same faults are injected into local processes in `tests/jobs/`.
"""

from __future__ import annotations

import time
from typing import Any

import httpx
import pytest

from tests.deploy.stack import containers, enrolled_participant
from tests.jobs.rest_client import Experimenter, Participant

pytestmark = pytest.mark.slow


def _wait_until_training(participant: Participant, job_id: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = participant.job(job_id).json()
        if job["stage"] == "train" and job["state"] == "running":
            return
        assert job["state"] not in ("succeeded", "failed"), "the job ended before the kill"
        time.sleep(0.2)
    raise AssertionError("the job never reached its train stage")


def test_killing_the_trainers_mid_job_still_completes_it_once(
        docker_client: Any, experimenter: Experimenter, compose_project: str) -> None:
    study = experimenter.create_study("compose: trainer killed")
    participant = enrolled_participant(experimenter, study["id"], 1)
    job = participant.train_and_test()
    _wait_until_training(participant, job["id"], 300)
    trainers = containers(docker_client, compose_project, "trainer")
    for container in trainers:
        container.kill(signal="SIGKILL")
    for container in trainers:
        container.start()
    done = participant.wait_job(job["id"], timeout_s=900)
    assert done["state"] == "succeeded", done.get("error")
    assert [entry["policy_id"] for entry in participant.history()] == [
        done["result"]["policy_id"]]


def test_a_redis_restart_loses_no_job(docker_client: Any, experimenter: Experimenter,
                                      compose_project: str) -> None:
    study = experimenter.create_study("compose: redis restarted")
    # Two queued behind each other on the one trainer: one in flight, one waiting in Redis.
    participants = [enrolled_participant(experimenter, study["id"], n) for n in range(2)]
    jobs = [participant.train_and_test() for participant in participants]
    for container in containers(docker_client, compose_project, "redis"):
        container.restart(timeout=0)
    for participant, job in zip(participants, jobs, strict=True):
        done = participant.wait_job(job["id"], timeout_s=900)
        assert done["state"] == "succeeded", done.get("error")
        assert len(participant.history()) == 1


def test_a_store_stopped_mid_job_costs_no_job_and_the_gateway_says_why(
        docker_client: Any, experimenter: Experimenter, compose_project: str) -> None:
    study = experimenter.create_study("compose: store stopped")
    participant = enrolled_participant(experimenter, study["id"], 7)
    job = participant.train_and_test()
    _wait_until_training(participant, job["id"], 300)
    stores = containers(docker_client, compose_project, "store")
    for container in stores:
        container.stop(timeout=5)
    try:
        answer = participant.job(job["id"])
        assert answer.status_code == 503, answer.text
        assert "session store does not answer" in answer.text, answer.text
        # The workers keep the job's writes and retry them: give them something to retry.
        time.sleep(5)
    finally:
        for container in stores:
            container.start()
    _wait_until_answering(participant, job["id"], 120)
    done = participant.wait_job(job["id"], timeout_s=900)
    assert done["state"] == "succeeded", done.get("error")
    assert [entry["policy_id"] for entry in participant.history()] == [
        done["result"]["policy_id"]]


def _wait_until_answering(participant: Participant, job_id: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            if participant.job(job_id).status_code == 200:
                return
        except httpx.TransportError:
            pass
        time.sleep(1)
    raise AssertionError("the gateway never reached the restarted store")
