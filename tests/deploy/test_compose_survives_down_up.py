"""The stack's data outlives its containers: `docker-compose down` (volumes kept) and `up` again
keep every study, participant session, policy and history in PostgreSQL's volume, and a job
waiting in Redis's queue in its append-only file.

It runs after the other compose tests (pytest takes the files in name order), since it takes the
whole stack down; deploy/compose-test.sh names the compose command in
`INTERPRET_TEST_COMPOSE_COMMAND` and the store's URL in `INTERPRET_TEST_STORE_URL` (the test reads
a child job there; the token is the stack's `INTERPRET_STORE_TOKEN`).
"""

from __future__ import annotations

import contextlib
import os
import shlex
import subprocess
import time
from typing import Any

import pytest

from interpretrt.store_api.client import StoreClient
from interpretrt.store_api.errors import NotFound
from tests.deploy.stack import answers, containers, enrolled_participant
from tests.jobs.rest_client import Experimenter
from tests.support.services import wait_for

pytestmark = pytest.mark.slow


@pytest.fixture
def compose_command() -> list[str]:
    command = os.environ.get("INTERPRET_TEST_COMPOSE_COMMAND")
    if not command or not os.environ.get("INTERPRET_TEST_STORE_URL"):
        pytest.skip("INTERPRET_TEST_COMPOSE_COMMAND or INTERPRET_TEST_STORE_URL is not set: name "
                    "the compose command that started the stack and its store (make test-deploy "
                    "does)")
    return shlex.split(command)


def test_studies_sessions_policies_and_a_queued_job_survive_down_and_up(
        docker_client: Any, experimenter: Experimenter, compose_project: str,
        compose_command: list[str]) -> None:
    study = experimenter.create_study("compose: down and up")
    taught = enrolled_participant(experimenter, study["id"], 3)
    done = taught.wait_job(taught.train_and_test()["id"], timeout_s=900)
    assert done["state"] == "succeeded", done.get("error")
    policy_id = done["result"]["policy_id"]

    # With the trainers stopped, the next job's train step waits in Redis when the stack goes down.
    waiting = enrolled_participant(experimenter, study["id"], 4)
    for container in containers(docker_client, compose_project, "trainer"):
        container.stop(timeout=10)
    job = waiting.train_and_test()
    _wait_until_queued(f"{job['id']}-train", timeout_s=300)

    _compose(compose_command, "down", "-t", "20")
    assert not docker_client.containers.list(
        filters={"label": f"com.docker.compose.project={compose_project}"}), \
        "containers still running after docker-compose down"
    _compose(compose_command, "up", "-d", "--no-build")
    # The same session token still works: the participant need not join again.
    wait_for(answers(lambda: taught.http.get("/history")), 240,
             "the gateway to answer a participant after `up`", interval_s=1)
    assert [entry["policy_id"] for entry in taught.history()] == [policy_id]
    assert taught.http.get(f"/policies/{policy_id}").status_code == 200
    finished = waiting.wait_job(job["id"], timeout_s=900)
    assert finished["state"] == "succeeded", finished.get("error")
    assert [entry["policy_id"] for entry in waiting.history()] == [
        finished["result"]["policy_id"]]


def _compose(command: list[str], *args: str) -> None:
    result = subprocess.run([*command, *args], capture_output=True, text=True, timeout=300,
                            check=False)
    assert result.returncode == 0, (f"{' '.join([*command, *args])} failed "
                                    f"({result.returncode}): {result.stderr[-2000:]}")


def _wait_until_queued(job_id: str, timeout_s: float) -> None:
    """Until the store holds `job_id` as queued: its message is then in Redis (the chain sends it
    right after creating it). The parent's own stage still names the last step that reported."""
    store = StoreClient(os.environ["INTERPRET_TEST_STORE_URL"],
                        os.environ["INTERPRET_STORE_TOKEN"])
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            with contextlib.suppress(NotFound):
                job = store.get_job(job_id)
                assert job.state == "queued", f"{job_id} is {job.state}, not waiting: {job}"
                time.sleep(2)  # the send follows the creation
                return
            time.sleep(0.5)
    finally:
        store.close()
    raise AssertionError(f"job {job_id} was not created within {timeout_s:.0f} s")
