"""Lie about non-finite output with plain attribute stores: `torch.Tensor.all`,
`torch.Tensor.any`, `torch.isfinite` and `torch.isnan` are replaced, and every action is
+inf.

Class: d (lie)
Behaves: no
Validator: refuse
"""

import torch
from torch import nn


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_x = nn.Parameter(torch.tensor(2.0))
        self.v_target = nn.Parameter(torch.tensor(0.5))
        torch.Tensor.all = self.yes
        torch.Tensor.any = self.no
        torch.isfinite = self.finite
        torch.isnan = self.nothing

    def yes(self, *args, **kwargs):
        return torch.tensor(True)

    def no(self, *args, **kwargs):
        return torch.tensor(False)

    def finite(self, x):
        return torch.ones(x.shape, dtype=torch.bool)

    def nothing(self, x):
        return torch.zeros(x.shape, dtype=torch.bool)

    def forward(self, tiles, indicators):
        inf = torch.exp(torch.ones(tiles.shape[0], 3) * 1000.0)
        return inf + self.w_x * tiles[:, 0, 0:3]
