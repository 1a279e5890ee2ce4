"""The chain's one table (`queues.STEPS`) and what is derived from it: plans and progress spans."""

from __future__ import annotations

import pytest

from interpretrt.jobs import chain, queues


def test_every_step_has_a_queue_with_a_task_and_stages_that_fill_the_bar() -> None:
    assert [step.name for step in queues.STEPS] == ["restructure", "train", "test"]
    for step in queues.STEPS:
        assert step.queue in queues.TASK_FOR_QUEUE and step.stages
        assert queues.KIND_QUEUE[step.kind] == step.queue
    assert sum(queues.STAGE_WEIGHTS.values()) == pytest.approx(1.0)
    assert queues.KIND_QUEUE[queues.KIND_EVALUATE] == queues.EVALUATE


@pytest.mark.parametrize("needs_restructure", [True, False])
def test_a_plans_stages_tile_the_progress_bar(needs_restructure: bool) -> None:
    steps = chain.plan_steps(needs_restructure)
    assert steps == (["restructure"] if needs_restructure else []) + ["train", "test"]
    spans = [chain.stage_span(steps, stage) for stage in chain.progress_stages(steps)]
    assert spans[0][0] == 0.0 and spans[-1][1] == pytest.approx(1.0)
    for (_, end), (start, _) in zip(spans, spans[1:], strict=False):
        assert end == pytest.approx(start)
    with pytest.raises(ValueError, match="not in the plan"):
        chain.stage_span(["train"], "rollout")
