"""InterPReT+ through the real job system: a study protocol's `finetune` turns the train stage's
fine-tuning on, and what it changed reaches the job's result and the stored policy's artefact.

Real Celery workers (one per queue, a fine-tuning budget of 8 s) on a private Redis, against the
real store process; the demonstration is the gamepad teacher's on a real track.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from interpretrt.jobs import chain, dispatch, queues
from interpretrt.jobs.context import JobContext
from tests.jobs.participants import INSTRUCTIONS, wait_finished
from tests.jobs.system_under_test import System

pytestmark = pytest.mark.slow
BUDGET_S = 8.0


@pytest.fixture(scope="module")
def workers(system: System) -> Iterator[System]:
    nodes = [f"{queue}-ft" for queue in queues.QUEUES]
    for queue, node in zip(queues.QUEUES, nodes, strict=True):
        system.start_worker(queue, node, env={"INTERPRET_JOBS_FINETUNE_BUDGET_S": str(BUDGET_S)})
    system.wait_workers_ready(nodes)
    yield system


def _participant(context: JobContext, study_id: int) -> int:
    from interpretrt.carracing.teachers import drive_demonstration

    participant = context.store.create_participant(study_id, condition="interpret")
    if context.store.protocol(participant.id).stage == "consent":  # a study with a protocol
        # no background questions and no practice: consent leads straight to teaching
        context.store.consent(participant.id, True)
        assert context.store.protocol(participant.id).stage == "teaching"
    demo = drive_demonstration("gamepad", 2, seed=0, max_steps=300)
    context.store.add_demonstration(participant.id, demo.to_npz())
    for text in INSTRUCTIONS:
        context.store.add_instruction(participant.id, text)
    return participant.id


def test_a_finetune_protocol_tunes_the_structure_and_says_what_changed(
        workers: System, context: JobContext) -> None:
    from interpretrt.gateway.strategy_plain import plain_strategy
    from interpretrt.gateway.strategy_text import artifact_header, strategy_of
    from interpretrt.policy.artifact import load_artifact

    quick = {"background_questions": [], "practice": {"required": False},
             "evaluation_profile": "quick"}
    plus = context.store.create_study("InterPReT+", protocol={**quick, "finetune": True})
    paper = context.store.create_study("the paper's", protocol=quick)
    assert plus.protocol is not None and plus.protocol.finetune
    assert paper.protocol is not None and not paper.protocol.finetune  # off by default
    tuned_id, plain_id = _participant(context, plus.id), _participant(context, paper.id)

    tuned_job = dispatch.submit_train_and_test(context, tuned_id)
    assert tuned_job.payload["finetune"] is True
    (done,) = wait_finished(context, [tuned_job.id], 300)
    assert done.state == "succeeded", done.error
    training = context.store.get_job(chain.child_id(tuned_job.id, "train"))
    result = training.result["finetune"]
    assert "error" not in result, result
    # a real search ran within the worker's budget (8 s, and one generation's overrun at most)
    assert result["evaluations"] > 1 and result["generations"] >= 1
    assert result["seconds"] < 3 * BUDGET_S + 30
    messages = result["messages"]
    assert messages and messages[0].startswith(("After learning from your drives it practised "
                                                "on your track", "It practised on your track"))
    (policy,) = context.store.list_policies(tuned_id)
    artifact = context.store.policy_weights(policy.id)
    sections = load_artifact(artifact).sections
    assert "learned_check" in sections  # the check judged the fine-tuned structure
    if result["improved"]:
        # the trainer's noise guard drove what it kept with shaky controls too: no worse there
        assert result["guard_before"] is not None, result
        assert result["guard_after"] >= result["guard_before"], result
        assert any("\u2192" in text for text in messages[1:])
        assert sections["finetune"]["messages"] == messages
        # ... and the strategy page says it, in the same words
        page = plain_strategy(artifact_header(artifact))
        assert messages[0] in page.warnings and messages[1] in page.warnings
        assert any(w.startswith("Fine-tuned in the simulator") for w in
                   strategy_of(artifact).warnings)
    else:
        assert "finetune" not in sections and result["score_after"] == result["score_before"]

    plain_job = dispatch.submit_train_and_test(context, plain_id)
    assert plain_job.payload["finetune"] is False
    (done,) = wait_finished(context, [plain_job.id], 300)
    assert done.state == "succeeded", done.error
    assert "finetune" not in context.store.get_job(
        chain.child_id(plain_job.id, "train")).result
