"""Twenty participants train at once through the gateway's REST API.

Against a running stack when `INTERPRET_TEST_BASE_URL` (and `INTERPRET_TEST_EXPERIMENTER_KEY`)
name one (a `docker compose up` stack, say); otherwise against a local `interpret up` with two
workers per queue, started and stopped here.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from interpretrt.launcher.ports import free_ports
from interpretrt.launcher.stack import gateway_installed
from tests.jobs.participants import INSTRUCTIONS
from tests.jobs.rest_client import Experimenter, Participant
from tests.jobs.system_under_test import FAST_JOBS
from tests.support.factories import synthetic_demonstration
from tests.support.services import wait_for

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not gateway_installed(), reason="the gateway is not installed")]

N_PARTICIPANTS = 20


def _local_stack(tmp: Path) -> Iterator[Experimenter]:
    port, store_port, simulator_port, dead_redis_port = free_ports(4)
    env = {**os.environ, **FAST_JOBS,
           "INTERPRET_LAUNCHER_GATEWAY_PORT": str(port),
           "INTERPRET_LAUNCHER_STORE_PORT": str(store_port),
           "INTERPRET_LAUNCHER_SIMULATOR_PORT": str(simulator_port),
           "INTERPRET_LAUNCHER_REDIS_URL": f"redis://127.0.0.1:{dead_redis_port}/0",
           "INTERPRET_LAUNCHER_START_TIMEOUT_S": "150",
           "INTERPRET_GATEWAY_TRACK_SEED": "1234"}
    log_path = tmp / "up.log"
    with open(log_path, "wb") as log:
        launcher = subprocess.Popen(
            [sys.executable, "-c", "from interpretrt.cli.main import main; main()", "up",
             "--data-dir", str(tmp / "data"), "--workers-per-queue", "2"],
            env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        wait_for(lambda: "Press Ctrl-C" in log_path.read_text() or launcher.poll() is not None,
                 240, "interpret up", interval_s=0.5)
        assert launcher.poll() is None, log_path.read_text()
        assert re.search(r"started worker-train2 ", log_path.read_text())
        yield Experimenter(f"http://127.0.0.1:{port}", "dev-experimenter-key")
    finally:
        launcher.send_signal(signal.SIGINT)
        try:
            launcher.wait(60)
        except subprocess.TimeoutExpired:
            os.killpg(launcher.pid, signal.SIGKILL)
            launcher.wait(10)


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
