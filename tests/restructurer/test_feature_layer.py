"""The feature-layer variant: the prompt addendum, the openai path, the offline generator, training.

The paper's third variant (the feature-engineered MLP): only `RacecarFeatures` is generated, an
MLP F -> 80 -> 3 on top learns the actions.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from interpretrt.demonstration import Demonstration
from interpretrt.policy.checks import check_structure
from interpretrt.restructurer.concepts import CONCEPTS
from interpretrt.restructurer.errors import RestructureFailed
from interpretrt.restructurer.features import (
    OfflineFeatureLayer,
    build_feature_blocks,
    compose_code,
    feature_layer_problem,
)
from interpretrt.restructurer.offline import OfflineRestructurer
from interpretrt.restructurer.pipeline import restructure
from interpretrt.restructurer.prompts import build_messages, load_template, render_task
from interpretrt.restructurer.settings import LLMSettings
from tests.restructurer.chat_server import ChatServer, Reply
from tests.restructurer.conftest import loopback_settings

INSTRUCTION_SETS = [
    ["slow down before turns"],
    ["stay in the middle of the road", "avoid the grass", "never go faster than 50"],
    ["Desired speed is 70.", "steer smoothly", "look further ahead"],
    ["brake before sharp corners", "go as fast as you can", "keep the car straight"],
]

ACTIONS_REPLY = """[Variables]
 * steer, gas, brake (float32, shape=(B,)): the actions

[Code]
```py
import torch
from torch import nn


class RacecarFeatures(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_x = nn.Parameter(torch.tensor(0.3))
        self.v_target = nn.Parameter(torch.tensor(0.5))

    def forward(self, tiles, indicators):
        near_x = tiles[:, 0, 0]
        speed = indicators[:, 0]
        steer = torch.clamp(self.w_x * near_x, -1.0, 1.0)
        gas = torch.clamp(self.v_target - speed, 0.0, 1.0)
        brake = torch.clamp(speed - self.v_target, 0.0, 1.0)
        return torch.stack([steer, gas, brake], dim=1)
```
"""


def feature_reply(instructions: list[str]) -> str:
    return OfflineFeatureLayer(use_embedding=False).restructure(instructions).to_reply()


def policy_reply() -> str:
    return OfflineRestructurer(use_embedding=False).restructure(["stay in the middle"]).to_reply()


def n_listed_features(variables: str) -> int:
    return len(re.findall(r"^ \* feature \d+, ", variables, flags=re.MULTILINE))


# --- the prompt ------------------------------------------------------------------------------


def test_feature_layer_prompt_is_the_task_plus_the_addendum() -> None:
    texts = ["slow down before turns"]
    plain = build_messages(texts)
    feature = build_messages(texts, variant="feature_layer")
    assert [m["content"] for m in feature[:3]] == [m["content"] for m in plain[:3]]
    task = feature[-1]["content"]
    assert task.startswith(render_task(texts).rstrip("\n"))
    assert load_template("feature_layer.md").strip() in task
    assert "RacecarFeatures" in task and "(B, F)" in task and "[Variables]" in task
    assert "RacecarFeatures" not in plain[-1]["content"]
    assert "${" not in task


def test_unknown_variant_is_refused_with_the_allowed_names() -> None:
    with pytest.raises(ValueError, match="structure, feature_layer"):
        build_messages(["x"], variant="features")
    with pytest.raises(ValueError, match="feature_layer"):
        restructure(["x"], "offline", variant="mlp", use_cache=False)


# --- the openai provider path (loopback chat server) -----------------------------------------


def test_openai_feature_layer_reply_is_accepted(tmp_path: Path) -> None:
    texts = ["slow down before turns", "stay in the middle"]
    with ChatServer([Reply(text=feature_reply(texts))]) as server:
        result = restructure(texts, settings=loopback_settings(server, tmp_path),
                             variant="feature_layer")
    assert result.report.ok and result.attempts == 1
    assert result.report.params_without_grad == []
    assert result.report.output_shape[1] == n_listed_features(result.structure.variables)
    assert result.structure.provider == "openai" and "class RacecarFeatures" in (
        result.structure.code)
    sent = server.requests[0]["messages"][-1]["content"]
    assert "Feature Layer Only" in sent and "* slow down before turns" in sent


def test_a_reply_returning_actions_is_sent_back_and_repaired(tmp_path: Path) -> None:
    good = feature_reply(["stay in the middle"])
    with ChatServer([Reply(text=ACTIONS_REPLY), Reply(text=good)]) as server:
        result = restructure(["stay in the middle"], settings=loopback_settings(server, tmp_path),
                             variant="feature_layer")
    assert result.attempts == 2 and result.report.ok
    repair = server.requests[1]["messages"][-1]["content"]
    assert "returns the actions (brake, gas, steer) instead of features" in repair
    assert result.audit[0]["error"].startswith("`RacecarFeatures.forward` returns the actions")


def test_a_reply_without_the_features_class_is_repaired(tmp_path: Path) -> None:
    good = feature_reply(["stay in the middle"])
    with ChatServer([Reply(text=policy_reply()), Reply(text=good)]) as server:
        result = restructure(["stay in the middle"], settings=loopback_settings(server, tmp_path),
                             variant="feature_layer")
    assert result.attempts == 2 and result.report.ok
    assert "RacecarFeatures" in server.requests[1]["messages"][-1]["content"]


def test_always_returning_actions_is_refused_in_one_sentence(tmp_path: Path) -> None:
    with ChatServer([Reply(text=ACTIONS_REPLY)]) as server, pytest.raises(
            RestructureFailed) as info:
        restructure(["stay in the middle"], settings=loopback_settings(server, tmp_path),
                    variant="feature_layer")
    assert len(server.requests) == 3 and info.value.attempts == 3
    message = str(info.value)
    assert message.startswith("The language model did not produce a usable policy after 3 tries")
    assert "instead of features" in message and "\n" not in message and message.endswith(".")


def test_whole_policy_variant_still_accepts_a_policy(tmp_path: Path) -> None:
    with ChatServer([Reply(text=policy_reply())]) as server:
        result = restructure(["stay in the middle"], settings=loopback_settings(server, tmp_path))
    assert result.report.ok and "Feature Layer Only" not in (
        server.requests[0]["messages"][-1]["content"])


def test_variant_is_part_of_the_cache_key(tmp_path: Path) -> None:
    settings = LLMSettings(cache_dir=tmp_path)
    texts = ["slow down before turns"]
    policy = restructure(texts, "offline", settings=settings)
    first = restructure(texts, "offline", settings=settings, variant="feature_layer")
    again = restructure(texts, "offline", settings=settings, variant="feature_layer")
    assert not policy.cached and not first.cached and again.cached
    assert "class RacecarPolicy" in policy.structure.code
    assert "class RacecarFeatures" in again.structure.code
    assert again.structure.code == first.structure.code
    assert restructure(texts, "offline", settings=settings).structure.code == (
        policy.structure.code)


# --- the offline generator ---------------------------------------------------------------------


@pytest.mark.parametrize("instructions", INSTRUCTION_SETS)
def test_offline_feature_layers_pass_the_feature_mlp_check(instructions: list[str]) -> None:
    structure = OfflineFeatureLayer(use_embedding=False).restructure(instructions)
    report = check_structure(structure.code, kind="feature_mlp")
    assert report.ok, report.error
    assert report.params_without_grad == [] and report.warnings == []
    assert report.output_shape[1] == n_listed_features(structure.variables)
    assert feature_layer_problem(structure, report) is None
    for name in ("speed", "near_x", "near_theta"):
        assert re.search(rf"^ \* feature \d+, {name} ", structure.variables, re.MULTILINE)
    assert structure.description and structure.connections and structure.unmapped == []


def test_each_concept_adds_features_and_all_together_pass() -> None:
    keys = [concept.key for concept in CONCEPTS]
    base, _ = build_feature_blocks([], {})
    n_base = len(base[0].features)
    for key in keys:
        blocks, missing = build_feature_blocks([key], {})
        assert missing == [] and sum(len(b.features) for b in blocks) > n_base, key
    blocks, _ = build_feature_blocks(keys, {"v_cap": 0.5, "v_target": 0.7})
    report = check_structure(compose_code(blocks), kind="feature_mlp")
    assert report.ok and report.params_without_grad == [], report.error


def test_stated_numbers_set_the_initial_targets() -> None:
    code = OfflineFeatureLayer(use_embedding=False).restructure(
        ["Desired speed is 70.", "never go faster than 50"]).code
    assert "self.v_target = nn.Parameter(torch.tensor(0.7))" in code
    assert "self.v_cap = nn.Parameter(torch.tensor(0.5), requires_grad=False)" in code


def test_unmapped_instructions_are_reported() -> None:
    structure = OfflineFeatureLayer(use_embedding=False).restructure(
        ["play jazz", "slow down before turns"])
    assert structure.unmapped == ["play jazz"]
    assert any('"play jazz" matched no driving concept' in note for note in structure.notes)
    only_jazz = OfflineFeatureLayer(use_embedding=False).restructure(["play jazz"])
    assert only_jazz.unmapped == ["play jazz"]
    assert any("features of the fixed structure" in note for note in only_jazz.notes)


def test_problem_check_tells_features_from_actions() -> None:
    from interpretrt.policy.structure import parse_reply

    actions = parse_reply(ACTIONS_REPLY)
    report = check_structure(actions.code, kind="feature_mlp")
    assert report.ok  # shape-wise a (B, 3) is a valid feature layer ...
    problem = feature_layer_problem(actions, report)
    assert problem is not None and "instead of features" in problem  # ... but it is the actions


# --- training on a teacher's demonstration -------------------------------------------------------


@pytest.fixture(scope="module")
def demo() -> Demonstration:
    from interpretrt.carracing.teachers import drive_demonstration

    return drive_demonstration("expert", track_seed=1, max_steps=300)


@pytest.mark.slow
@pytest.mark.parametrize("instructions", INSTRUCTION_SETS[:3])
def test_offline_feature_layer_trains_with_a_falling_loss(instructions: list[str],
                                                         demo: Demonstration) -> None:
    from interpretrt.policy.training import BCConfig, train

    code = OfflineFeatureLayer(use_embedding=False).restructure(instructions).code
    result = train("feature_mlp", [demo], BCConfig(n_batches=50), code=code)
    curve = result.loss_curve
    assert len(curve) == 50 and all(value == value for value in curve)
    first, last = sum(curve[:10]) / 10, sum(curve[-10:]) / 10
    assert last < 0.8 * first, (first, last)
    assert any(name.startswith("features.") for name in result.learned_params)


# --- the command line ---------------------------------------------------------------------------


def _cli(*args: str, tmp_path: Path) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ, INTERPRET_LLM_CACHE_DIR=str(tmp_path), INTERPRET_LLM_PROVIDER="offline")
    command = [sys.executable, "-c", "from interpretrt.cli.main import main; main()", *args]
    return subprocess.run(command, capture_output=True, text=True, env=env, timeout=120)


@pytest.mark.slow
def test_cli_prints_and_validates_a_feature_layer(tmp_path: Path) -> None:
    done = _cli("restructure", "--variant", "feature_layer", "slow down before turns", "--json",
                tmp_path=tmp_path)
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert out["ok"] is True and out["variant"] == "feature_layer"
    assert "class RacecarFeatures" in out["structure"]["code"]
    assert out["output_shape"][1] == n_listed_features(out["structure"]["variables"])
    text = _cli("restructure", "--variant", "feature_layer", "slow down before turns",
                tmp_path=tmp_path)
    assert text.returncode == 0, text.stderr
    assert "features to an MLP" in " ".join(text.stdout.split())


def test_cli_refuses_an_unknown_variant(tmp_path: Path) -> None:
    done = _cli("restructure", "x", "--variant", "mlp", tmp_path=tmp_path)
    assert done.returncode != 0 and "feature_layer" in done.stderr
