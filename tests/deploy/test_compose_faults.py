"""Fault injection on a running compose stack, with the `docker` SDK.

These need a Docker engine and a stack started with `docker compose up` whose gateway is at
`INTERPRET_TEST_BASE_URL` (experimenter key in `INTERPRET_TEST_EXPERIMENTER_KEY`). Where no
engine answers (as on the development machine, which has none) or no stack is named, they are
skipped and say so; the same faults are injected into local processes in `tests/jobs/`.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from typing import Any

import pytest

from tests.jobs.participants import INSTRUCTIONS
from tests.jobs.rest_client import Experimenter, Participant
from tests.jobs.system_under_test import synthetic_demonstration

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def docker_client() -> Iterator[Any]:
    import docker
    from docker.errors import DockerException

    try:
        client = docker.from_env(timeout=5)
        client.ping()
    except DockerException as exc:
        pytest.skip(f"no Docker engine answers ({exc.__class__.__name__}): the compose "
                    "fault-injection tests need `docker compose up` running")
    yield client
    client.close()


@pytest.fixture(scope="module")
def experimenter(docker_client: Any) -> Experimenter:
    base_url = os.environ.get("INTERPRET_TEST_BASE_URL")
    if not base_url:
        pytest.skip("INTERPRET_TEST_BASE_URL is not set: name the compose stack's gateway "
                    "(e.g. http://127.0.0.1:8000) to run the fault-injection tests")
    return Experimenter(base_url.rstrip("/"),
                        os.environ.get("INTERPRET_TEST_EXPERIMENTER_KEY", ""))


def _containers(client: Any, service: str) -> list[Any]:
    found = client.containers.list(filters={"label": f"com.docker.compose.service={service}"})
    assert found, f"no running container of compose service {service!r}"
    return found


def _participant(experimenter: Experimenter, study_id: int, number: int) -> Participant:
    enrolled = experimenter.enrol(study_id, "interpret")
    participant = Participant(experimenter.base_url, enrolled["join_code"])
    participant.upload_demonstration(synthetic_demonstration(number, steps=400).to_npz())
    for text in INSTRUCTIONS:
        participant.instruct(text)
    return participant


def _wait_until_training(participant: Participant, job_id: str, timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        job = participant.job(job_id).json()
        if job["stage"] == "train" and job["state"] == "running":
            return
        assert job["state"] not in ("succeeded", "failed"), "the job ended before the kill"
        time.sleep(0.2)
    raise AssertionError("the job never reached its train stage")


def test_killing_the_trainers_mid_job_still_completes_it_once(docker_client: Any,
                                                             experimenter: Experimenter) -> None:
    study = experimenter.create_study("compose: trainer killed")
    participant = _participant(experimenter, study["id"], 1)
    job = participant.train_and_test()
    _wait_until_training(participant, job["id"], 300)
    trainers = _containers(docker_client, "trainer")
    for container in trainers:
        container.kill(signal="SIGKILL")
    for container in trainers:
        container.start()
    done = participant.wait_job(job["id"], timeout_s=900)
    assert done["state"] == "succeeded", done.get("error")
    assert [entry["policy_id"] for entry in participant.history()] == [
        done["result"]["policy_id"]]


def test_a_redis_restart_loses_no_job(docker_client: Any, experimenter: Experimenter) -> None:
    study = experimenter.create_study("compose: redis restarted")
    participants = [_participant(experimenter, study["id"], n) for n in range(4)]
    jobs = [participant.train_and_test() for participant in participants]
    for container in _containers(docker_client, "redis"):
        container.restart(timeout=0)
    for participant, job in zip(participants, jobs, strict=True):
        done = participant.wait_job(job["id"], timeout_s=900)
        assert done["state"] == "succeeded", done.get("error")
        assert len(participant.history()) == 1
