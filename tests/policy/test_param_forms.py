"""Which parameters enter a structure only through a sign-free form (abs, softplus, exp, square)."""

from __future__ import annotations

import math

import pytest

from interpretrt.policy.param_forms import (
    effective_value,
    forms_from_text,
    is_sign_free,
    parameter_forms,
)

CODE = """
import torch
from torch import nn
import torch.nn.functional as F


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.a = nn.Parameter(torch.tensor(-0.1))
        self.b = nn.Parameter(torch.tensor(0.2))
        self.c = nn.Parameter(torch.tensor(-2.0))
        self.d = nn.Parameter(torch.tensor(0.5))
        self.e = nn.Parameter(torch.tensor(0.8))
        self.f = nn.Parameter(torch.tensor(0.3))
        self.g = nn.Parameter(torch.tensor(0.3))
        self.h = nn.Parameter(torch.tensor(0.1))
        self.k = nn.Parameter(torch.tensor(0.1))

    def forward(self, tiles, indicators):
        x = tiles[:, 0, 0]
        a = torch.abs(self.a) * x + self.a.abs() * x
        b = self.b * x + torch.abs(self.b)
        c = F.softplus(self.c) * x + nn.functional.softplus(self.c)
        d = torch.exp(self.d) * x
        e = 1.0 / (self.e * self.e) + self.f ** 2
        local_g = self.g
        g = torch.abs(local_g) * x
        h = torch.abs(self.h) + torch.exp(self.h)
        k = F.softplus(self.k, beta=2.0) * x
        out = a + b + c + d + e + g + h + k
        return torch.stack([out, out, out], dim=1)
"""


def test_forms_are_read_from_the_code() -> None:
    assert parameter_forms(CODE) == {
        "a": "abs", "b": "signed", "c": "softplus", "d": "exp", "e": "square", "f": "square",
        "g": "abs", "h": "mixed", "k": "mixed"}


def test_code_that_does_not_parse_says_nothing() -> None:
    assert parameter_forms("def broken(:") == {}


def test_effective_values() -> None:
    assert effective_value("abs", -0.3) == 0.3
    assert effective_value("softplus", -3.2) == pytest.approx(math.log1p(math.exp(-3.2)))
    assert effective_value("softplus", 800.0) == 800.0  # no overflow
    assert effective_value("exp", math.log(0.2)) == pytest.approx(0.2)
    assert effective_value("square", -0.7) == 0.7  # 1 / (v * v) still means the speed v
    assert effective_value("signed", -0.3) == -0.3 and effective_value("mixed", -0.3) == -0.3
    assert all(is_sign_free(f) for f in ("abs", "softplus", "exp", "square", "mixed"))
    assert not is_sign_free("signed") and not is_sign_free(None)


def test_forms_from_the_connections_text() -> None:
    text = ("computed as softplus(w_damp) * yaw_rate - |w_heading| * theta + w_x * x; "
            "abs(self.look_width) wide; exp(log_gap)")
    assert forms_from_text(text, ["w_damp", "w_heading", "w_x", "look_width", "log_gap"]) == {
        "w_damp": "softplus", "w_heading": "abs", "look_width": "abs", "log_gap": "exp"}

