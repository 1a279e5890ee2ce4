"""Twenty participants train at once through the gateway's REST API.

Against a running stack when `INTERPRET_TEST_BASE_URL` (and `INTERPRET_TEST_EXPERIMENTER_KEY`)
name one (a `docker compose up` stack, say); otherwise against a local `interpret up` with two
workers per queue, started and stopped here.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from interpretrt.launcher.stack import gateway_installed
from tests.jobs.launcher_process import interpret_up
from tests.jobs.participants import INSTRUCTIONS
from tests.jobs.rest_client import Experimenter, Participant
from tests.jobs.system_under_test import FAST_JOBS
from tests.support.factories import synthetic_demonstration
from tests.support.services import ServiceError

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not gateway_installed(), reason="the gateway is not installed")]

N_PARTICIPANTS = 20


def _local_stack(tmp: Path) -> Iterator[Experimenter]:
    env = {**FAST_JOBS, "INTERPRET_LAUNCHER_START_TIMEOUT_S": "150",
           "INTERPRET_GATEWAY_TRACK_SEED": "1234"}
    with interpret_up(tmp, env, ("--workers-per-queue", "2")) as up:
        up.wait_running(240)
        assert re.search(r"started worker-train2 ", up.text()), up.text()
        try:
            yield Experimenter(f"http://127.0.0.1:{up.ports['gateway']}", "dev-experimenter-key")
        finally:
            up.service.send_signal(signal.SIGINT)  # a clean stop; what outlives it is killed
            with contextlib.suppress(ServiceError):
                up.service.wait_exit(60)


@pytest.fixture(scope="module")
def experimenter(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Experimenter]:
    base_url = os.environ.get("INTERPRET_TEST_BASE_URL")
    if base_url:
        yield Experimenter(base_url.rstrip("/"),
                           os.environ.get("INTERPRET_TEST_EXPERIMENTER_KEY",
                                          "dev-experimenter-key"))
        return
    yield from _local_stack(Path(tmp_path_factory.mktemp("rest-stack")))


def _one_participant(experimenter: Experimenter, study_id: int,
                     number: int) -> tuple[Participant, dict]:
    condition = "interpret" if number % 2 else "baseline"
    enrolled = experimenter.enrol(study_id, condition)
    participant = Participant(experimenter.base_url, enrolled["join_code"])
    participant.upload_demonstration(synthetic_demonstration(number).to_npz())
    if condition == "interpret":
        for text in INSTRUCTIONS:
            participant.instruct(text)
    job = participant.train_and_test()
    return participant, participant.wait_job(job["id"], timeout_s=300)


def test_twenty_participants_train_through_the_gateway(experimenter: Experimenter) -> None:
    study = experimenter.create_study("twenty at once")
    with ThreadPoolExecutor(max_workers=N_PARTICIPANTS) as pool:
        outcomes = list(pool.map(lambda n: _one_participant(experimenter, study["id"], n),
                                 range(N_PARTICIPANTS)))
    try:
        for participant, job in outcomes:
            assert job["state"] == "succeeded", (participant.id, job.get("error"))
            history = participant.history()
            assert len(history) == 1 and history[0]["participant_id"] == participant.id
            assert history[0]["policy_id"] == job["result"]["policy_id"]
        first, second = outcomes[0][0], outcomes[1][0]
        assert second.job(outcomes[0][1]["id"]).status_code in (403, 404), \
            "a participant must not read another participant's job"
        assert first.job(outcomes[0][1]["id"]).status_code == 200
        assert len({job["result"]["policy_id"] for _, job in outcomes}) == N_PARTICIPANTS
    finally:
        for participant, _ in outcomes:
            participant.close()
