"""Helpers for the tests against a running compose stack (fixtures in conftest.py)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import httpx

from tests.jobs.participants import INSTRUCTIONS
from tests.jobs.rest_client import Experimenter, Participant
from tests.jobs.system_under_test import synthetic_demonstration

#: The services deploy/compose.test.yml starts.
STARTED = ("redis", "postgres", "store", "simulator", "gateway", "restructurer", "trainer",
           "evaluator", "reconciler", "flower")


def answers(get: Callable[[], httpx.Response]) -> Callable[[], bool]:
    """A check for `tests.support.wait_for`: `get()` answers 200 (a refused or timed-out
    connection is "not yet": the service may still be starting)."""
    def check() -> bool:
        try:
            return get().status_code == 200
        except httpx.TransportError:
            return False
    return check


def containers(client: Any, project: str, service: str) -> list[Any]:
    """The running containers of one compose service (of `project` when one is named)."""
    labels = [f"com.docker.compose.service={service}"]
    if project:
        labels.append(f"com.docker.compose.project={project}")
    found = client.containers.list(filters={"label": labels})
    assert found, f"no running container of compose service {service!r}"
    return found


def enrolled_participant(experimenter: Experimenter, study_id: int, number: int,
                         npz: bytes | None = None) -> Participant:
    """A participant of the interpret arm with one demonstration and the usual instructions."""
    enrolled = experimenter.enrol(study_id, "interpret")
    participant = Participant(experimenter.base_url, enrolled["join_code"])
    participant.upload_demonstration(
        npz if npz is not None else synthetic_demonstration(number, steps=400).to_npz())
    for text in INSTRUCTIONS:
        participant.instruct(text)
    return participant
