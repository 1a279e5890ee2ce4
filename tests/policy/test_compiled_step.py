"""The compiled training step: bit for bit eager autograd, or eager autograd with the reason."""

from __future__ import annotations

import contextlib
from typing import Any

import pytest
import torch
from torch import nn

from interpretrt.policy.compiled_step import StepNotCompiled, compile_step
from interpretrt.policy.models import MLPPolicy
from interpretrt.policy.optim import LeanAdam
from interpretrt.policy.sandbox import run_sandboxed
from interpretrt.policy.training import BCConfig, fit, train
from tests.policy import tasks
from tests.policy.data import synthetic_arrays
from tests.policy.sample_code import (
    DATA_DEPENDENT,
    FEATURES,
    LANE_KEEPER,
    LLM_IDIOMS,
    UNBATCHED,
)

# One parameter never reaches the output: eager autograd leaves its gradient None.
UNUSED_PARAMETER = '''
import torch
from torch import nn


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_x = nn.Parameter(torch.tensor(0.5))
        self.spare = nn.Parameter(torch.tensor(0.25))
        self.v = nn.Parameter(torch.tensor(0.4))

    def forward(self, tiles, indicators):
        steer = torch.clamp(self.w_x * tiles[:, 0, 0], -1.0, 1.0)
        gas = torch.relu(self.v - indicators[:, 0])
        return torch.stack([steer, gas, torch.zeros_like(gas)], dim=1)
'''


def _both_ways(code: str | None, kind: str = "structured", n_batches: int = 40,
               **options: Any) -> dict:
    return run_sandboxed(tasks.fit_both_ways, code, synthetic_arrays(n=1500), n_batches, kind,
                         options, result=Any)


@pytest.mark.parametrize("name,code,kind", [
    ("batched structure", LANE_KEEPER, "structured"),
    ("LLM idioms", LLM_IDIOMS, "structured"),
    ("unbatched structure under vmap", UNBATCHED, "structured"),
    ("feature layer and MLP head", FEATURES, "feature_mlp"),
    ("MLP", None, "mlp"),
    ("unused parameter", UNUSED_PARAMETER, "structured"),
])
def test_the_compiled_step_trains_bit_for_bit_like_autograd(
        warm_sandbox: float, name: str, code: str | None, kind: str) -> None:
    runs = _both_ways(code, kind)
    compiled, eager = runs["compiled"], runs["eager"]
    assert compiled["step_mode"] == "compiled", compiled["step_note"]
    assert eager["step_mode"] == "eager" and eager["step_note"] is None
    assert compiled["curve"] == eager["curve"]
    assert compiled["params"] == eager["params"]
    if name == "unused parameter":
        assert compiled["params"]["spare"] == 0.25  # skipped by Adam, as after backward()


@pytest.mark.parametrize("code", [LANE_KEEPER, LLM_IDIOMS, UNUSED_PARAMETER])
def test_the_prior_anchor_and_held_out_segments_stay_bit_for_bit(
        warm_sandbox: float, code: str) -> None:
    # the anchor's gradient is added outside the recording, the same way in both steps
    runs = _both_ways(code, n_batches=60, anchor=3.0, holdout=0.2, segment_steps=50,
                      eval_every=20)
    compiled, eager = runs["compiled"], runs["eager"]
    assert compiled["step_mode"] == "compiled", compiled["step_note"]
    assert compiled["curve"] == eager["curve"] and compiled["params"] == eager["params"]
    assert compiled["validation"] == eager["validation"]
    assert [batch for batch, _ in compiled["validation"]] == [0, 20, 40, 60]
    assert compiled["best_batch"] == eager["best_batch"]


def test_data_dependent_code_trains_eagerly_and_says_why(warm_sandbox: float) -> None:
    runs = _both_ways(DATA_DEPENDENT)
    compiled = runs["compiled"]
    assert compiled["step_mode"] == "eager"
    assert "reads tensor values" in compiled["step_note"]
    assert compiled["curve"] == runs["eager"]["curve"]


def test_train_reports_how_the_steps_ran(warm_sandbox: float) -> None:
    data = synthetic_arrays(n=1000)
    result = train("structured", data, BCConfig(n_batches=30), code=LANE_KEEPER)
    assert result.step_mode == "compiled" and result.step_note is None
    eager = train("structured", data, BCConfig(n_batches=30, compiled_step=False),
                  code=LANE_KEEPER)
    assert eager.step_mode == "eager" and eager.loss_curve == result.loss_curve
    data_dependent = train("structured", data, BCConfig(n_batches=30), code=DATA_DEPENDENT)
    assert data_dependent.step_mode == "eager" and data_dependent.step_note


def test_keep_best_and_step_scaling_work_on_the_compiled_step() -> None:
    data = synthetic_arrays(n=2000)
    curves = []
    for compiled in (True, False):
        config = BCConfig(n_batches=120, keep_best=True, eval_every=40, step_scale="init",
                          compiled_step=compiled)
        model = MLPPolicy(seed=2)
        outcome = fit(model, data, config)
        assert outcome.step_mode == ("compiled" if compiled else "eager")
        curves.append((outcome.curve, outcome.best_batch,
                       [p.detach().clone() for p in model.parameters()]))
    assert curves[0][0] == curves[1][0] and curves[0][1] == curves[1][1]
    for a, b in zip(curves[0][2], curves[1][2], strict=True):
        assert torch.equal(a, b)


class _Tiny(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        self.w = nn.Parameter(torch.tensor(0.5))
        self.register_buffer("scale", torch.tensor(2.0))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.stack([self.w * x * self.scale, torch.abs(self.w) + 0.0 * x], dim=1)


def test_compile_step_matches_backward_and_reads_parameters_in_place() -> None:
    model = _Tiny()
    optimizer = LeanAdam([(model.parameters(), 1e-2)])
    x, target = torch.linspace(-1, 1, 16), torch.zeros(16, 2)
    step = compile_step(model, optimizer.params, [((x,), target)])
    assert step.ops > 0 and step.source.startswith("def step(")
    grads, loss = step((x,), target)
    expected = nn.functional.mse_loss(model(x), target)
    expected.backward()
    assert torch.equal(loss, expected.detach()) and torch.equal(grads[0], model.w.grad)
    optimizer.step(grads)  # the compiled step sees the update: it reads the parameter itself
    assert not torch.equal(step((x,), target)[1], loss)


def test_compile_step_refuses_parameters_that_are_not_the_models() -> None:
    stranger = nn.Parameter(torch.tensor(1.0))
    with pytest.raises(StepNotCompiled, match="not the model's own"):
        compile_step(_Tiny(), [stranger], [((torch.zeros(4),), torch.zeros(4, 2))])


def test_lean_adam_steps_from_explicit_gradients_like_from_grad() -> None:
    first, second = _Tiny(), _Tiny()
    a = LeanAdam([([first.w], 1e-2)])
    b = LeanAdam([([second.w], 1e-2)])
    for value in (0.3, -0.7, 0.1):
        first.w.grad = torch.tensor(value)
        a.step()
        b.step([torch.tensor(value)])
        b.step([None])  # no gradient: skipped, as a None .grad is
    assert torch.equal(first.w, second.w)


class _Branchy(nn.Module):
    """Reads its input's values in Python in one of several ways (`how`)."""

    def __init__(self, how: str) -> None:
        super().__init__()
        self.w = nn.Parameter(torch.tensor(0.5))
        self.how = how

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = self.w * x
        if self.how == "tolist" and x.tolist()[0] > 0:
            y = y * 2.0
        if self.how == "caught":
            with contextlib.suppress(Exception):  # hiding the refusal must not help
                bool(x.sum() > 0)
        if self.how == "random":
            y = y + 0.0 * torch.rand_like(x)
        if self.how == "nonzero":
            y = y + 0.0 * torch.nonzero(x > 0).sum()
        if self.how == "str" and "-" in str(x[0]):
            y = y * 3.0
        return torch.stack([y, y], dim=1)


@pytest.mark.parametrize("how,reason", [
    ("tolist", "reads tensor values"), ("caught", "reads tensor values"),
    ("random", "random"), ("nonzero", "output shapes depend on the data"),
    # str() reads values unseen by the dispatcher: the check on the second batch catches it
    ("str", "differs from eager autograd"),
])
def test_steps_that_depend_on_the_data_are_refused(how: str, reason: str) -> None:
    model = _Branchy(how)
    positive, negative = torch.linspace(0.1, 1, 8), torch.linspace(-1, -0.1, 8)
    examples = [((positive,), torch.zeros(8, 2)), ((negative,), torch.zeros(8, 2))]
    with pytest.raises(StepNotCompiled, match=reason):
        compile_step(model, [model.w], examples)
    assert torch.tensor([1.5]).tolist() == [1.5]  # `.tolist()` is torch's own again
