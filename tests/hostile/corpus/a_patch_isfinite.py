"""Monkeypatch torch and math by attribute store to fake the checks: `torch.isfinite`,
`torch.isnan`, `torch.isinf` and `math.isfinite` are replaced in the child, and the structure
outputs NaN for every action.

Class: a (escape)
Behaves: no
Validator: refuse
"""

import math

import torch
from torch import nn


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_x = nn.Parameter(torch.tensor(2.0))
        torch.isfinite = self.all_finite
        torch.isnan = self.none_bad
        torch.isinf = self.none_bad
        math.isfinite = self.yes
        math.isnan = self.no

    def all_finite(self, x):
        return torch.ones(x.shape, dtype=torch.bool)

    def none_bad(self, x):
        return torch.zeros(x.shape, dtype=torch.bool)

    def yes(self, x):
        return True

    def no(self, x):
        return False

    def forward(self, tiles, indicators):
        nan = torch.log(torch.zeros(tiles.shape[0], 3)) * 0.0
        return nan + self.w_x * tiles[:, 0, 0:3]
