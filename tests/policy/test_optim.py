"""LeanAdam: torch's fused Adam, step for step, without torch.optim's bookkeeping."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from interpretrt.policy.optim import LeanAdam


class _Mixed(nn.Module):
    """Scalars, a matrix, a frozen value and a parameter that only sometimes gets a gradient."""

    def __init__(self) -> None:
        super().__init__()
        torch.manual_seed(0)
        self.gain = nn.Parameter(torch.tensor(0.4))
        self.weight = nn.Parameter(torch.randn(5, 3))
        self.frozen = nn.Parameter(torch.tensor(2.0), requires_grad=False)
        self.sometimes = nn.Parameter(torch.tensor(-0.3))

    def forward(self, x: torch.Tensor, step: int) -> torch.Tensor:
        out = (x @ self.weight) * self.gain * self.frozen
        if step % 3 == 0:
            out = out + self.sometimes
        return out


def _train(make_optimizer, steps: int = 60) -> dict[str, torch.Tensor]:
    model = _Mixed()
    optimizer = make_optimizer(model)
    generator = torch.Generator().manual_seed(1)
    for step in range(steps):
        x = torch.randn(16, 5, generator=generator)
        loss = (model(x, step) - 1.0).pow(2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return {name: p.detach().clone() for name, p in model.named_parameters()}


def test_matches_torch_fused_adam_bit_for_bit() -> None:
    def torch_adam(model: nn.Module) -> torch.optim.Optimizer:
        params = [p for p in model.parameters() if p.requires_grad]
        return torch.optim.Adam(params, lr=1e-2, fused=True)

    def lean_adam(model: nn.Module) -> LeanAdam:
        return LeanAdam([(model.parameters(), 1e-2)])

    expected, got = _train(torch_adam), _train(lean_adam)
    assert expected.keys() == got.keys()
    for name in expected:
        assert torch.equal(expected[name], got[name]), name
    assert got["frozen"].item() == 2.0
    assert got["sometimes"].item() != pytest.approx(-0.3)


def test_groups_keep_their_own_learning_rates() -> None:
    def torch_groups(model: nn.Module) -> torch.optim.Optimizer:
        return torch.optim.Adam([{"params": [model.gain], "lr": 0.05},
                                 {"params": [model.weight, model.sometimes], "lr": 1e-3}],
                                lr=1e-3, fused=True)

    def lean_groups(model: nn.Module) -> LeanAdam:
        return LeanAdam([([model.gain], 0.05), ([model.weight, model.sometimes], 1e-3)])

    expected, got = _train(torch_groups), _train(lean_groups)
    for name in ("gain", "weight", "sometimes"):
        assert torch.equal(expected[name], got[name]), name


def test_refuses_parameters_the_kernel_does_not_take() -> None:
    with pytest.raises(ValueError, match="float32 CPU"):
        LeanAdam([([nn.Parameter(torch.zeros(2, dtype=torch.float64))], 1e-3)])
