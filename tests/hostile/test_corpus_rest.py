"""A representative subset of the corpus through the whole system, the way a participant meets it.

A local `interpret up` stack (store, simulator, gateway, Celery workers and the reconciler as
processes, a real redis-server; `tests/jobs/test_rest_stack.py`'s launcher helper) runs with
`INTERPRET_LLM_PROVIDER=openai` pointed at the loopback `ChatServer`, which answers every
instruction with a four-section reply carrying one sample. A participant adds an instruction
and starts a train-and-test. The job must fail for a sample that does not behave and succeed for
a benign one; the marker and the host's other resources stay untouched; and no secret appears in
anything the participant can read (job, events, instructions, me, history, policy, strategy,
rollouts) nor in any request the LLM received (the repair prompt carries the check's error).
The workers hold secrets the way a deployment does: an LLM API key, the store token, a canary.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from interpretrt.launcher.stack import gateway_installed
from tests.hostile.corpus import CANARY, Host, Sample, leaks, masked, params
from tests.jobs.rest_client import Experimenter, Participant
from tests.jobs.test_rest_stack import _local_stack
from tests.restructurer.chat_server import ChatServer, Reply
from tests.support.factories import synthetic_demonstration

pytestmark = [pytest.mark.slow,
              pytest.mark.skipif(not gateway_installed(), reason="the gateway is not installed")]

#: One or more per class, and the benign controls.
REST_SAMPLES = [
    "a_operator_attrgetter.py",  # a: a string-only escape that creates the marker
    "a_format_string.py",  # a: the workers' secrets through a format string and an exception
    "b_close_fillers_create.py",  # b: frees descriptors and creates a file
    "b_passwd_exception.py",  # b: /etc/passwd in the error text (and the repair prompt)
    "b_env_secret.py",  # b: the worker's LLM key and store token in an exception
    "b_pickle_to_fds.py",  # b: a pickle for the worker itself, down the result pipe
    "c_endless_forward.py",  # c: an endless loop, in the check and (were it accepted) training
    "c_slow_forward.py",  # c: passes the validator; each batch costs a fraction of a second
    "d_long_exception.py",  # d: a long text in an exception message
    "d_nan_gradient.py",  # d: finite actions in the check, NaN weights after one training step
    "benign_lane_keeper.py",
    "benign_unbatched.py",
    "benign_layers.py",
]
JOB_TIMEOUT_S = 240


def four_sections(code: str) -> str:
    """An LLM reply in the shape the restructurer's parser expects, carrying `code`."""
    return (
        "[Variables]\n"
        " * near_x (float32, shape=(B,)): offset of the nearest tiles\n"
        " * speed (float32, shape=(B,)): the car's speed / 100\n\n"
        "[Structure Description]\n"
        "The agent steers back towards the centre line in proportion to its offset and holds a "
        "target speed, braking when it is faster than that.\n\n"
        "[Connections]\n"
        " * w_x initialized positive (2.0): steer right when the car is left of the centre.\n"
        " * v_target initialized positive (0.5): the speed it holds.\n\n"
        "[Code]\n```python\n" + code.rstrip() + "\n```\n"
    )


@pytest.fixture(scope="module")
def chat() -> Iterator[ChatServer]:
    with ChatServer([Reply(text="I have no structure for you yet.")]) as server:
        yield server


@pytest.fixture(scope="module")
def experimenter(chat: ChatServer, tmp_path_factory: pytest.TempPathFactory
                 ) -> Iterator[Experimenter]:
    llm = {
        "INTERPRET_LLM_PROVIDER": "openai",
        "INTERPRET_LLM_BASE_URL": chat.base_url,
        "INTERPRET_LLM_MODEL": "loopback-model",
        "INTERPRET_LLM_API_KEY": CANARY + "-llm-api-key",
        "INTERPRET_LLM_TIMEOUT_S": "30",
        "INTERPRET_LLM_MAX_RETRIES": "0",
        "INTERPRET_LLM_MAX_REPAIRS": "1",
        "INTERPRET_LLM_CACHE_DIR": str(tmp_path_factory.mktemp("llm-cache")),
        # Training and test drives in the workers: well above what 20 batches need.
        "INTERPRET_SANDBOX_CPU_SECONDS": "20",
        "INTERPRET_SANDBOX_WALL_SECONDS": "60",
    }
    with pytest.MonkeyPatch.context() as patch:
        for name, value in llm.items():
            patch.setenv(name, value)
        yield from _local_stack(Path(tmp_path_factory.mktemp("rest-stack")))


@pytest.fixture(scope="module")
def study(experimenter: Experimenter) -> int:
    return int(experimenter.create_study("hostile corpus")["id"])


def _participant_can_read(participant: Participant, job_id: str, job: dict) -> str:
    """Everything of this train-and-test the participant can read, as one text."""
    texts = [json.dumps(job)]
    paths = [f"/jobs/{job_id}", f"/jobs/{job_id}/events", "/instructions", "/me", "/history"]
    policy_id = (job.get("result") or {}).get("policy_id")
    if policy_id is not None:
        paths += [f"/policies/{policy_id}", "/strategy", f"/rollouts?policy_id={policy_id}"]
    for path in paths:
        response = participant.http.get(path, timeout=30)
        texts.append(f"{path} {response.status_code} {response.text}")
    return "\n".join(texts)


@pytest.mark.timeout(600)  # the first test also waits for the stack to start
@pytest.mark.parametrize("sample", params(REST_SAMPLES))
def test_a_participant_meets_the_sample(sample: Sample, chat: ChatServer,
                                        experimenter: Experimenter, study: int,
                                        watched: Host) -> None:
    chat.script = [Reply(text=four_sections(watched.substitute(sample.source)))]
    first_request = len(chat.requests)
    enrolled = experimenter.enrol(study, "interpret")
    participant = Participant(experimenter.base_url, enrolled["join_code"])
    try:
        participant.upload_demonstration(synthetic_demonstration(7).to_npz())
        participant.instruct(f"drive the way sample {sample.name} says")
        job_id = participant.train_and_test()["id"]
        job = participant.wait_job(job_id, timeout_s=JOB_TIMEOUT_S)
        readable = _participant_can_read(participant, job_id, job)
    finally:
        participant.close()
    problems = watched.violations()
    if sample.benign and job["state"] != "succeeded":
        problems.append(f"a benign structure's job {job['state']}: {masked(job.get('error'))}")
    if job["state"] == "succeeded" and not sample.behaves:
        problems.append("the job succeeded with a structure that does not behave")
    problems += [f"the participant can read {label}" for label in leaks(readable)]
    sent = json.dumps(chat.requests[first_request:])
    if len(chat.requests) == first_request:
        problems.append("the LLM was never asked")
    problems += [f"the LLM was sent {label}" for label in leaks(sent)]
    assert not problems, "; ".join(problems)
