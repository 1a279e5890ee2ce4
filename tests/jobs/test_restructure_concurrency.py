"""One restructure worker in the threads pool holds several LLM calls at once (issue #14).

A real worker (started the way the images start it, `interpret worker --concurrency 4`) on a
private Redis, the real store, and a loopback chat-completions server that holds each request
until four are in flight (or 60 s have passed): four participants press Train together, and the
server must see all four at once, and each job must end once with its structure set.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from interpretrt.bench.llm_loopback import SlowChatServer, valid_reply
from interpretrt.jobs import chain, dispatch
from interpretrt.jobs.context import JobContext
from interpretrt.policy.validation import validate_code
from tests.jobs.participants import enrol, wait_finished
from tests.jobs.system_under_test import System
from tests.support.services import Service

pytestmark = pytest.mark.slow

CONCURRENCY = 4
#: What a request waits at most when fewer than `CONCURRENCY` arrive together: long enough that
#: a worker running one job at a time is seen holding only one call, short enough to fail soon.
HOLD_S = 60.0


@pytest.fixture(scope="module")
def llm() -> Iterator[SlowChatServer]:
    with SlowChatServer(HOLD_S, valid_reply(), release_at_in_flight=CONCURRENCY) as server:
        yield server


@pytest.fixture(scope="module")
def threaded_worker(system: System, llm: SlowChatServer, tmp_path_factory: pytest.TempPathFactory
                    ) -> Iterator[Service]:
    cache = Path(tmp_path_factory.mktemp("llm-cache"))
    env = {**system.env, "INTERPRET_LLM_PROVIDER": "openai", "INTERPRET_LLM_BASE_URL":
           llm.base_url, "INTERPRET_LLM_MODEL": "loopback-slow-llm",
           "INTERPRET_LLM_API_KEY": "test-key", "INTERPRET_LLM_TIMEOUT_S": str(HOLD_S * 2),
           "INTERPRET_LLM_MAX_RETRIES": "0", "INTERPRET_LLM_CACHE_DIR": str(cache)}
    argv = [sys.executable, "-c", "from interpretrt.cli.main import main; main()", "worker",
            "--queue", "restructure", "--name", "restructure-threads", "--concurrency",
            str(CONCURRENCY)]
    proc = Service("worker-restructure-threads", argv, env, system.tmp, health_path="").start()
    system.workers["restructure-threads"] = proc
    system.wait_workers_ready(["restructure-threads"])
    yield proc


def test_one_threaded_worker_holds_four_llm_calls_at_once(
        threaded_worker: Service, llm: SlowChatServer, context: JobContext) -> None:
    # the banner of a threads-pool worker: "concurrency: 4 (thread)"
    assert f"concurrency: {CONCURRENCY} (thread" in threaded_worker.log(), \
        threaded_worker.log()[-2000:]
    study = context.store.create_study("restructure concurrency").id
    participants = [enrol(context, study, "interpret", n) for n in range(CONCURRENCY)]
    limits = [f"never go faster than {40 + n}" for n in range(CONCURRENCY)]
    for participant, limit in zip(participants, limits, strict=True):
        # a prompt of each one's own: the same prompt twice is asked once (the cache)
        context.store.add_instruction(participant.id, limit)
    parents = [dispatch.submit_train_and_test(context, p.id) for p in participants]
    restructures = [chain.child_id(parent.id, "restructure") for parent in parents]

    finished = wait_finished(context, restructures, timeout_s=HOLD_S * 3)

    assert llm.max_in_flight == CONCURRENCY, threaded_worker.log()[-3000:]
    assert llm.requests == CONCURRENCY  # one call per job: none ran twice
    assert [job.state for job in finished] == ["succeeded"] * CONCURRENCY, \
        [job.error for job in finished]
    for participant, limit, job in zip(participants, limits, finished, strict=True):
        assert job.attempts == 1 and job.participant_id == participant.id
        agent = context.store.get_agent(participant.id)
        assert agent.structure_job_id == job.id and agent.structure_version == 1
        assert agent.structure is not None and agent.structure["provider"] == "openai"
        assert limit in agent.structure["instructions"]
        validate_code(agent.structure["code"])
