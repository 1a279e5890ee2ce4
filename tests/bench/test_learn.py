"""`interpret bench learn`: the curriculum, the bar's arithmetic, and the command end to end."""

from __future__ import annotations

import json
import subprocess
import sys
from types import SimpleNamespace

import pytest

from interpretrt.bench.learn import (
    RECIPES,
    LearnConfig,
    bar_verdict,
    build_structure,
    intent_verdict,
    steps_to_target,
)
from interpretrt.bench.learn_curriculum import PROFILE_ORDER, STRETCH_STEPS, curriculum
from interpretrt.bench.learn_structures import PROTOTYPES, prototype_code
from interpretrt.carracing.start import NOMINAL_START
from interpretrt.carracing.suite_conditions import CONDITIONS
from interpretrt.policy.validation import validate_code


def test_curriculum_is_seeded_starts_nominal_and_uses_no_expert() -> None:
    first = curriculum(train_seed=3, seed=1)
    assert first == curriculum(train_seed=3, seed=1)
    assert first != curriculum(train_seed=3, seed=2)
    assert len(first) == len(PROFILE_ORDER)
    assert first[0].start == NOMINAL_START and first[0].teacher == "delayed"
    assert "expert" not in {spec.teacher for spec in first}
    assert len({spec.start for spec in first}) == len(first)


def test_curriculum_starts_match_what_they_say() -> None:
    specs = curriculum(train_seed=0, seed=0)
    by_why = {spec.why: spec for spec in specs}
    assert by_why["a cautious lap from a standstill"].start.speed == 0.0
    assert abs(by_why["a short stretch, starting near the edge of the road"]
               .start.lateral_offset) >= 0.12
    assert abs(by_why["a stretch starting turned away from the road"].start.heading_offset) >= 0.4
    assert by_why["a late-reacting lap from a fast start"].start.speed >= 70


def test_curriculum_refuses_an_empty_budget() -> None:
    with pytest.raises(ValueError, match="at least one demonstration"):
        curriculum(0, 0, count=0)


def _rows(*pairs: tuple[int, float, float]) -> list[dict]:
    def run(eas: float) -> dict:
        return {"nominal": SimpleNamespace(eas=eas)}

    return [{"steps": steps, "structured": run(s), "mlp": run(m)} for steps, s, m in pairs]


def test_steps_to_target_takes_the_first_size_that_reaches_it() -> None:
    rows = _rows((500, 30.0, 10.0), (1100, 46.0, 20.0), (2000, 44.0, 50.0))
    assert steps_to_target(rows, "structured") == 1100
    assert steps_to_target(rows, "mlp") == 2000
    assert steps_to_target(rows, "mlp", target=60.0) is None


def _conditions(structured: float, mlp: float) -> dict:
    return {name: {"structured": structured, "mlp": mlp} for name in CONDITIONS}


def test_bar_needs_every_margin_and_fewer_demonstrations() -> None:
    assert bar_verdict(_conditions(60, 50), {"structured": 1000, "mlp": 2000})["met"]
    short = bar_verdict(_conditions(57, 50), {"structured": 1000, "mlp": 2000})
    assert not short["met"] and not any(short["robust"].values())
    assert short["differences"]["noise"] == pytest.approx(7.0)
    slow = bar_verdict(_conditions(60, 50), {"structured": 1500, "mlp": 2000})
    assert slow["robust"]["unseen"] and not slow["fewer_demonstrations"]
    never = bar_verdict(_conditions(60, 50), {"structured": 1500, "mlp": None})
    assert never["fewer_demonstrations"] and never["steps_ratio"] is None
    assert not bar_verdict(_conditions(60, 50), {"structured": None, "mlp": None})["met"]


@pytest.mark.parametrize("name", sorted(PROTOTYPES))
def test_prototypes_pass_the_validator(name: str) -> None:
    validate_code(prototype_code(name))


@pytest.mark.slow
def test_prototypes_dry_run_and_every_parameter_learns() -> None:
    from interpretrt.policy.checks import check_structure

    for name, code in PROTOTYPES.items():
        report = check_structure(code)
        assert report.ok, (name, report.error)
        assert report.params_without_grad == [], (name, report.params_without_grad)


def test_unknown_variant_names_the_choices() -> None:
    with pytest.raises(ValueError, match="choose offline or one of"):
        build_structure(LearnConfig(variant="nope"))


def test_config_refuses_bad_sizes() -> None:
    with pytest.raises(ValueError, match="sizes must be"):
        LearnConfig(sizes=(-1, 2))


def _cli(*args: str, timeout: float) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, "-c", "from interpretrt.cli.main import main; main()",
               "bench", "learn", *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout)


def test_cli_reports_a_bad_option_plainly() -> None:
    done = _cli("--sizes", "0", "--json", timeout=60)
    assert done.returncode == 1
    assert "sizes must be demonstration counts" in done.stderr


@pytest.mark.slow
def test_cli_json_has_the_issue_shape() -> None:
    done = _cli("--json", "--profile", "micro", "--sizes", "0,1,2", "--n-batches", "20",
                "--demo-max-steps", "120", "--processes", "1", "--train-seed", "4",
                timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout)
    assert set(report["conditions"]) == set(CONDITIONS)
    for pair in report["conditions"].values():
        assert set(pair) == {"structured", "mlp"}
        assert all(isinstance(value, float) and value >= 0 for value in pair.values())
    steps = report["demo_steps_to_45"]
    assert set(steps) == {"structured", "mlp"}
    assert all(value is None or isinstance(value, int) for value in steps.values())
    assert set(report["demo_steps_to_45_trained"]) == {"structured", "mlp"}
    assert [row["demos"] for row in report["curve"]] == [0, 1, 2]
    assert report["curve"][0]["steps"] == 0
    assert report["curve"][1]["steps"] == report["demonstrations"][0]["steps"] <= 120
    assert report["config"]["train_seed"] == 4
    assert isinstance(report["bar"]["met"], bool)
    # issue #13's view: the structure untrained, trained on all and on half the steps, the MLP
    for row in report["models"].values():
        assert set(row) == {"untrained", "structured", "structured_half", "mlp"}
    intent = report["intent"]
    assert set(intent["margins"]) == set(intent["beyond_nominal"]) == {
        "unseen", "edge", "noise_low", "noise_high"}
    assert intent["half_steps"] <= 0.5 * intent["full_steps"]
    assert isinstance(intent["met"], bool) and set(intent["edge_deadlocks"]) == set(
        report["models"]["nominal"])
    # micro: one run per condition, no spread to measure
    assert report["bar"]["ci95"] == {"unseen": None, "edge": None, "noise": None}
    assert report["bar"]["settled"] == {"unseen": False, "edge": False, "noise": False}
    assert report["finetune"] is None and report["config"]["finetune"] is False


def test_sign_flips_ignore_terms_that_only_shrank_to_zero() -> None:
    from interpretrt.bench.learn import _sign_flips

    result = SimpleNamespace(
        initial_params={"w_damp": 0.3, "w_offset": 0.1, "v": 0.5, "w": [1.0, 2.0]},
        learned_params={"w_damp": -0.2, "w_offset": -0.00001, "v": 0.7, "w": [-1.0, 2.0]},
    )
    assert _sign_flips(result, {}) == ["w_damp"]


def test_sign_flips_ignore_weights_whose_sign_does_nothing() -> None:
    from interpretrt.bench.learn import _sign_flips
    from interpretrt.policy.param_forms import parameter_forms

    # w_heading and look_width enter only through abs(), w_damp through softplus: the stored
    # signs crossing zero changes nothing the car does (the false "pushing the other way")
    code = """
import torch
from torch import nn


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_heading = nn.Parameter(torch.tensor(-0.1))
        self.look_width = nn.Parameter(torch.tensor(0.05))
        self.w_damp = nn.Parameter(torch.tensor(-3.0))
        self.w_aim = nn.Parameter(torch.tensor(0.2))

    def forward(self, tiles, indicators):
        near = torch.softmax(-tiles[:, :, 5] / torch.abs(self.look_width), dim=1)
        steer = (self.w_aim * (near * tiles[:, :, 0]).sum(dim=1)
                 - torch.abs(self.w_heading) * tiles[:, 0, 4]
                 + nn.functional.softplus(self.w_damp) * indicators[:, 2])
        return torch.stack([steer, indicators[:, 0], indicators[:, 0]], dim=1)
"""
    result = SimpleNamespace(
        initial_params={"w_heading": -0.1, "look_width": 0.05, "w_damp": -3.0, "w_aim": 0.2},
        learned_params={"w_heading": 0.25, "look_width": -0.12, "w_damp": 0.5, "w_aim": -0.1},
    )
    assert _sign_flips(result, parameter_forms(code)) == ["w_aim"]


def test_intervals_settle_only_when_the_runs_agree() -> None:
    from interpretrt.bench.learn_stats import bar_intervals

    def runs(structured: list[float], mlp: list[float]) -> dict:
        return {"structured": {c: structured for c in CONDITIONS},
                "mlp": {c: mlp for c in CONDITIONS}}

    clear = bar_intervals(runs([70.0, 70.5, 69.5, 70.2], [50.0, 50.4, 49.8, 50.1]), 8.0)
    low, high = clear["ci95"]["unseen"]
    assert 19.0 < low < 20.2 < high < 21.0 and all(clear["settled"].values())
    clearly_short = bar_intervals(runs([55.0, 55.2, 54.8], [50.0, 50.1, 49.9]), 8.0)
    assert clearly_short["ci95"]["edge"][1] < 8.0 and clearly_short["settled"]["edge"]
    spread = bar_intervals(runs([80.0, 60.0, 75.0, 55.0], [62.0, 58.0, 61.0, 60.0]), 8.0)
    low, high = spread["ci95"]["noise"]
    assert low < 8.0 < high and not any(spread["settled"].values())
    single = bar_intervals(runs([70.0], [50.0]), 8.0)
    assert single["ci95"]["unseen"] is None and not single["settled"]["unseen"]


def test_a_demonstrator_drives_every_row_of_the_curriculum_from_its_starts() -> None:
    plain = curriculum(train_seed=3, seed=1)
    gamepad = curriculum(train_seed=3, seed=1, demonstrator="gamepad")
    assert {spec.teacher for spec in gamepad} == {"gamepad"}
    assert [s.start for s in gamepad] == [s.start for s in plain]
    assert [s.seed for s in gamepad] == [s.seed for s in plain]
    # a stretch of road stays a stretch
    assert {s.max_steps for s, p in zip(gamepad, plain, strict=True)
            if p.teacher == "partial"} == {STRETCH_STEPS}
    with pytest.raises(ValueError, match="unknown demonstrator 'robot'"):
        curriculum(0, 0, demonstrator="robot")


def test_the_mlp_always_gets_the_paper_recipe_and_recipes_match_the_trainer() -> None:
    from interpretrt.policy.intent import RECIPES as TRAINER_RECIPES

    config = LearnConfig(recipe="intent", instructions=("always stay in the middle",))
    structure, mlp = config.bc_config("structured"), config.bc_config("mlp")
    from interpretrt.policy.intent import BASE_ANCHOR

    assert config.anchor_base == BASE_ANCHOR
    assert structure.anchor == 2.0 * BASE_ANCHOR and structure.holdout == 0.2
    assert mlp.anchor == 0.0 and mlp.holdout == 0.0
    assert RECIPES == TRAINER_RECIPES
    with pytest.raises(ValueError, match="recipe must be one of"):
        LearnConfig(recipe="magic")


def _models(**changes: float) -> dict[str, dict[str, float]]:
    base = {"untrained": 50.0, "structured": 52.0, "structured_half": 51.0, "mlp": 30.0}
    return {name: {**base, **({"structured": changes[name]} if name in changes else {})}
            for name in ("nominal", "unseen", "edge", "noise_low", "noise_high")}


def test_the_intent_bar_needs_every_part() -> None:
    half, full = {"steps": 400, "demos": 3}, {"steps": 1000, "demos": 12}
    none = dict.fromkeys(("untrained", "structured", "structured_half", "mlp"), 0)
    good = intent_verdict(_models(), none, half, full)
    assert good["met"] and good["never_worse"] and good["margins"]["edge"] == 21.0
    assert good["beyond_nominal"]["unseen"] == 0.0
    worse = intent_verdict(_models(edge=49.0), none, half, full)
    assert not worse["never_worse"] and not worse["met"]
    assert worse["change_from_prior"]["structured"]["edge"] == -1.0
    locked = intent_verdict(_models(), {**none, "structured": 1}, half, full)
    assert not locked["no_edge_deadlock"] and not locked["met"]
    too_many = intent_verdict(_models(), none, {"steps": 600, "demos": 6}, full)
    assert not too_many["met"]


def test_a_bad_finetune_budget_is_refused_only_when_it_would_run() -> None:
    LearnConfig(finetune_budget_s=0.0)  # off: the budget is never used
    with pytest.raises(ValueError, match="fine-tuning settings out of range"):
        LearnConfig(finetune=True, finetune_budget_s=0.0)
    done = _cli("--finetune", "--finetune-budget-s", "0", "--json", timeout=60)
    assert done.returncode == 1
    assert "fine-tuning settings out of range" in done.stderr


def test_the_finetune_effect_is_gain_over_trained_and_margin_over_the_mlp() -> None:
    from interpretrt.bench.finetune import finetune_effect

    models = {name: {"structured": 50.0, "finetuned": 53.0, "mlp": 30.0}
              for name in ("nominal", "unseen", "edge", "noise_low", "noise_high")}
    models["noise_high"]["finetuned"] = 48.0
    effect = finetune_effect(models)
    assert effect["gain"]["nominal"] == 3.0 and effect["gain"]["noise_high"] == -2.0
    assert set(effect["margins"]) == {"unseen", "edge", "noise_low", "noise_high"}
    assert effect["margins"]["noise_high"] == 18.0
    assert not effect["never_worse_than_trained"]
    models["noise_high"]["finetuned"] = 50.0
    assert finetune_effect(models)["never_worse_than_trained"]


@pytest.mark.slow
def test_cli_json_with_finetune_adds_the_finetuned_model() -> None:
    done = _cli("--json", "--profile", "micro", "--sizes", "0,1,2", "--n-batches", "20",
                "--demo-max-steps", "120", "--processes", "1", "--train-seed", "4",
                "--finetune", "--finetune-budget-s", "10", "--finetune-guard", "4", timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout)
    for row in report["models"].values():
        assert set(row) == {"untrained", "structured", "structured_half", "mlp", "finetuned"}
    # the older keys keep their two models
    assert all(set(pair) == {"structured", "mlp"} for pair in report["conditions"].values())
    tuned = report["finetune"]
    for name, gain in tuned["gain"].items():
        row = report["models"][name]
        assert gain == pytest.approx(row["finetuned"] - row["structured"])
    assert tuned["margins"]["edge"] == pytest.approx(
        report["models"]["edge"]["finetuned"] - report["models"]["edge"]["mlp"])
    assert tuned["never_worse_than_prior"] == all(
        row["finetuned"] >= row["untrained"] for row in report["models"].values())
    assert isinstance(tuned["never_worse_than_trained"], bool)
    assert tuned["edge_deadlocks"] == report["intent"]["edge_deadlocks"]["finetuned"]
    held = tuned["held_out"]
    assert held["edge_starts_among_finetune_starts"] == 0 and 1 <= held["finetune_starts"] <= 2
    # the noise guard drives with noise, never on one of the evaluation's noise streams
    assert held["noise"] is True and held["noise_streams_shared_with_the_evaluation"] == 0
    assert tuned["search"]["evaluations"] >= 1 and tuned["search"]["messages"]
    assert report["config"]["finetune"] is True and report["config"]["finetune_guard"] == 4
    assert "finetune_s" in report["timings"]
