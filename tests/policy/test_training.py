"""Behaviour cloning: the paper's recipe, deterministic, fast, in the sandbox."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from interpretrt.policy.artifact import load_artifact
from interpretrt.policy.errors import CodeRejected, TrainingError
from interpretrt.policy.sandbox import run_sandboxed
from interpretrt.policy.training import BCConfig, train
from tests.policy import tasks
from tests.policy.data import synthetic_arrays
from tests.policy.sample_code import FEATURES, LANE_KEEPER, UNBATCHED

SMALL = BCConfig(n_batches=200)


def test_structured_training_decreases_loss_and_reports_progress(warm_sandbox: float) -> None:
    seen: list[tuple[int, float]] = []
    result = train("structured", synthetic_arrays(), code=LANE_KEEPER,
                   progress=lambda b, loss: seen.append((b, loss)))
    assert len(result.loss_curve) == 800 and [b for b, _ in seen] == list(range(1, 801))
    assert np.mean(result.loss_curve[-50:]) < 0.5 * np.mean(result.loss_curve[:10])
    assert result.initial_params["w_x"] == 0.5
    assert result.learned_params["w_x"] != result.initial_params["w_x"]
    artifact = load_artifact(result.artifact)
    assert artifact.kind == "structured" and artifact.code == LANE_KEEPER
    assert artifact.loss_curve == result.loss_curve and artifact.config["lr"] == 1e-3


def test_training_is_deterministic(warm_sandbox: float) -> None:
    data = synthetic_arrays()
    first = train("structured", data, SMALL, code=LANE_KEEPER)
    second = train("structured", data, SMALL, code=LANE_KEEPER)
    assert first.loss_curve == second.loss_curve
    assert first.learned_params == second.learned_params
    other = train("structured", data, BCConfig(n_batches=200, seed=1), code=LANE_KEEPER)
    assert other.loss_curve != first.loss_curve


def test_mlp_training(warm_sandbox: float) -> None:
    data = synthetic_arrays()
    result = train("mlp", data, SMALL)
    again = train("mlp", data, SMALL)
    assert result.loss_curve == again.loss_curve
    assert result.loss_curve[-1] < result.loss_curve[0]
    artifact = load_artifact(result.artifact)
    assert artifact.weights["net.0.weight"].shape == (80, 58)
    wide = load_artifact(train("mlp", data, BCConfig(n_batches=5, mlp_inputs="all63")).artifact)
    assert wide.weights["net.0.weight"].shape == (80, 63)


def test_the_mlp_initialisation_and_the_batch_order_have_their_own_seeds(
        warm_sandbox: float) -> None:
    data = synthetic_arrays()
    few = {"n_batches": 20}
    base = train("mlp", data, BCConfig(**few))
    other_batches = train("mlp", data, BCConfig(seed=1, **few))
    other_init = train("mlp", data, BCConfig(init_seed=1, **few))
    # a new batch order starts from the same network, a new initialisation from another one
    assert other_batches.initial_params == base.initial_params
    assert other_batches.loss_curve != base.loss_curve
    assert other_init.initial_params != base.initial_params
    assert BCConfig.from_dict({"seed": 3}).init_seed == 0  # older configs still load


def test_unbatched_structure_trains_under_vmap(warm_sandbox: float) -> None:
    result = train("structured", synthetic_arrays(n=1000), SMALL, code=UNBATCHED)
    assert result.call_mode == "vmap"
    assert result.loss_curve[-1] < result.loss_curve[0]


def test_feature_mlp_trains(warm_sandbox: float) -> None:
    result = train("feature_mlp", synthetic_arrays(n=1000), SMALL, code=FEATURES)
    artifact = load_artifact(result.artifact)
    assert artifact.kind == "feature_mlp" and artifact.options["n_features"] == "4"
    assert result.loss_curve[-1] < result.loss_curve[0]


def test_options_beyond_the_paper_run(warm_sandbox: float) -> None:
    data = synthetic_arrays()
    best = train("structured", data, BCConfig(n_batches=200, keep_best=True), code=LANE_KEEPER)
    assert best.best_batch is not None and 50 <= best.best_batch <= 200
    scaled = train("structured", data, BCConfig(n_batches=50, step_scale="init"),
                   code=LANE_KEEPER)
    assert len(scaled.loss_curve) == 50


def test_trained_artifact_acts_in_a_sandbox(warm_sandbox: float) -> None:
    tiles, indicators, _ = synthetic_arrays(n=5)
    result = train("structured", synthetic_arrays(), SMALL, code=LANE_KEEPER)
    actions = run_sandboxed(tasks.act_with_artifact, result.artifact, tiles, indicators,
                            result=Any)
    assert actions.shape == (5, 3) and actions.dtype == np.float32
    assert np.all(actions[:, 1:] >= 0) and np.all(np.abs(actions[:, 0]) <= 1)


def test_demonstration_objects_are_accepted(warm_sandbox: float) -> None:
    demonstration = pytest.importorskip("interpretrt.demonstration")
    from interpretrt.carracing.start import NOMINAL_START

    tiles, indicators, actions = synthetic_arrays(n=300)
    demos = [demonstration.Demonstration(track_seed=1, start=NOMINAL_START, tiles=tiles,
                                         indicators=indicators, actions=actions, source="human")]
    assert len(train("mlp", demos, BCConfig(n_batches=3)).loss_curve) == 3


def test_bad_inputs_are_refused_with_reasons() -> None:
    with pytest.raises(TrainingError, match="no demonstrations"):
        train("mlp", [])
    with pytest.raises(TrainingError, match="kind"):
        train("tree", synthetic_arrays(n=10))
    with pytest.raises(CodeRejected, match="`os`"):
        train("structured", synthetic_arrays(n=10), code="import os\n" + LANE_KEEPER)
    tiles, indicators, actions = synthetic_arrays(n=10)
    actions[0, 0] = np.nan
    with pytest.raises(TrainingError, match="NaN"):
        train("mlp", (tiles, indicators, actions))
    with pytest.raises(TrainingError, match="lr"):
        BCConfig(lr=0)


def test_the_mlp_fast_path_trains_exactly_like_its_forward() -> None:
    import torch

    from interpretrt.policy.models import MLPPolicy
    from interpretrt.policy.training import fit

    class PlainForward(torch.nn.Module):  # the same MLP without the prepared-inputs path
        def __init__(self, mlp: MLPPolicy) -> None:
            super().__init__()
            self.mlp = mlp

        def forward(self, tiles: torch.Tensor, indicators: torch.Tensor) -> torch.Tensor:
            return self.mlp(tiles, indicators)

    data = synthetic_arrays()
    fast, plain = MLPPolicy(seed=3), PlainForward(MLPPolicy(seed=3))
    fast_curve = fit(fast, data, SMALL).curve
    plain_curve = fit(plain, data, SMALL).curve
    assert fast_curve == plain_curve
    for a, b in zip(fast.parameters(), plain.parameters(), strict=True):
        assert torch.equal(a, b)


# --- budgets: a structure that blows up or crawls is stopped early, with a sentence ------------

BLOWS_UP = '''
import torch
from torch import nn


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w = nn.Parameter(torch.tensor(1.0))

    def forward(self, tiles, indicators):
        zero = self.w - self.w
        return torch.stack([self.w / zero * tiles[:, 0, 0], indicators[:, 0], indicators[:, 1]],
                           dim=1)
'''

# Each forward does a few hundred thousand small tensor operations: well under the CPU limit
# per batch, far too slow for 800 batches.
CRAWLS = '''
import torch
from torch import nn


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w = nn.Parameter(torch.tensor(0.5))

    def forward(self, tiles, indicators):
        steer = tiles[:, 0, 0] * self.w
        for _ in range(3000):
            steer = steer * 1.0
        return torch.stack([steer, indicators[:, 0], indicators[:, 1]], dim=1)
'''


def test_training_stops_at_the_first_non_finite_loss(warm_sandbox: float) -> None:
    seen: list[int] = []
    with pytest.raises(TrainingError, match="at batch 1;"):
        train("structured", synthetic_arrays(n=600), code=BLOWS_UP,
              progress=lambda batch, _: seen.append(batch))
    assert seen == []  # it did not go on through the other 799 batches


def test_a_slow_structure_is_stopped_with_its_speed(warm_sandbox: float) -> None:
    seen: list[int] = []
    config = BCConfig(time_budget_s=2.0, compiled_step=False)
    expect = (r"too slow to train: [0-9.]+ s per batch, so 800 batches would take about "
              r"[0-9]+ s \(the limit is 2 s")
    with pytest.raises(TrainingError, match=expect):
        train("structured", synthetic_arrays(n=600), config, code=CRAWLS,
              progress=lambda batch, _: seen.append(batch))
    assert len(seen) < 100


def test_one_batch_over_its_budget_stops_training(warm_sandbox: float) -> None:
    config = BCConfig(batch_budget_s=0.001, compiled_step=False)
    with pytest.raises(TrainingError, match=r"one batch took [0-9.]+ s \(the limit is 0.0 s"):
        train("structured", synthetic_arrays(n=600), config, code=CRAWLS)


def test_budgets_must_be_positive() -> None:
    with pytest.raises(TrainingError, match="time_budget_s"):
        BCConfig(time_budget_s=0)


def test_a_step_note_of_unknown_shape_never_reaches_people() -> None:
    from interpretrt.policy.training import _Trained

    fields = {"weights": b"", "initial": b"", "parameters": [], "loss_curve":
              np.zeros(1, np.float32), "call_mode": "batched", "best_batch": None, "seconds": 1.0,
              "step_mode": "eager", "n_features": None,
              "validation": np.zeros((0, 2), np.float32), "held_out_steps": 0}
    leaked = _Trained(**fields, step_note="the eager step failed (root:x:0:0:root:/root)")
    assert leaked.step_note is None
    known = _Trained(**fields, step_note="it draws random numbers (aten::rand)")
    assert known.step_note == "it draws random numbers (aten::rand)"


def test_the_budget_counts_cpu_time_and_the_wall_clock_only_against_a_looser_bound() -> None:
    from interpretrt.policy.training import WALL_BUDGET_FACTOR, too_slow

    config = BCConfig(time_budget_s=30.0)  # 800 batches
    # A loaded machine: 20 ms of CPU a batch, three times that on the wall clock: it trains.
    assert too_slow(0.020, 0.060, config) is None
    # Too much computing, however quiet the machine.
    refusal = too_slow(0.050, 0.050, config)
    assert refusal is not None and "(the limit is 30 s" in str(refusal)
    # Waiting instead of computing (a forward that sleeps 0.4 s): the wall clock catches it.
    refusal = too_slow(0.001, 0.4, config)
    assert refusal is not None
    assert f"(the limit is {WALL_BUDGET_FACTOR * 30:.0f} s" in str(refusal)
    assert too_slow(float("nan"), 0.01, config) is not None
