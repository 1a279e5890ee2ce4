"""The train stage's recipe for a structure and the learned-values check it stores."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from interpretrt.jobs.settings import JobsSettings
from interpretrt.jobs.stages import StageFailed
from interpretrt.policy.artifact import load_artifact
from interpretrt.trainer.training_stage import DEFAULT_RECIPE, _checked, _config


def _run(payload: dict) -> SimpleNamespace:
    return SimpleNamespace(payload=payload, context=SimpleNamespace(settings=JobsSettings()))


def test_a_structure_trains_with_the_default_recipe_and_the_mlp_with_the_paper() -> None:
    assert DEFAULT_RECIPE == "intent"
    sure = _config(_run({"instructions": ["always stay in the middle"]}), "structured")
    hedged = _config(_run({"instructions": ["maybe stay in the middle"]}), "structured")
    assert sure.anchor > hedged.anchor > 0 and sure.holdout == 0.2
    paper = _config(_run({"instructions": ["always stay"], "recipe": "paper"}), "structured")
    assert paper.anchor == 0.0 and paper.holdout == 0.0
    mlp = _config(_run({"instructions": ["always stay"]}), "mlp")
    assert mlp.anchor == 0.0 and mlp.holdout == 0.0
    with pytest.raises(StageFailed, match="unknown recipe"):
        _config(_run({"recipe": "magic"}), "structured")


@pytest.mark.slow
def test_the_check_goes_into_the_artifact_the_strategy_page_reads() -> None:
    from interpretrt.carracing.teachers import drive_demonstration
    from interpretrt.policy.sandbox import warm_up
    from interpretrt.policy.training import prior_artifact
    from interpretrt.restructurer.offline import OfflineRestructurer

    warm_up()
    structure = OfflineRestructurer().restructure(["stay in the middle of the road"])
    demos = [drive_demonstration("gamepad", 2, seed=0, max_steps=50)]
    broken = load_artifact(prior_artifact(structure.code))
    broken.weights["core.w_traction"] = broken.weights["core.w_traction"] * 0.0 + 10.0
    from interpretrt.policy.artifact import save_artifact

    artifact, check = _checked(save_artifact(broken), {"code": structure.code}, demos)
    assert check["ok"] is False and check["track_seed"] == 2
    stored = load_artifact(artifact).sections["learned_check"]
    assert stored == {"ok": False, "messages": check["messages"]}
    assert any("no longer starts from standing" in m for m in stored["messages"])

    from interpretrt.gateway.strategy_plain import plain_strategy
    from interpretrt.gateway.strategy_text import artifact_header

    plain = plain_strategy(artifact_header(artifact))
    assert stored["messages"][0] in plain.warnings
