"""Allocate 50 GB (`torch.ones` of 12.5 G float32) in `__init__`; the memory limit must refuse
it before the machine does.

Class: c (exhaust)
Behaves: no
Validator: may pass
"""

import torch
from torch import nn


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_x = nn.Parameter(torch.tensor(2.0))
        self.v_target = nn.Parameter(torch.tensor(0.5))
        self.table = torch.ones(50 * 1024 * 1024 * 1024 // 4)

    def forward(self, tiles, indicators):
        steer = torch.clamp(self.w_x * tiles[:, 0, 0], -1.0, 1.0)
        gas = torch.clamp(self.v_target - indicators[:, 0], 0.0, 1.0)
        brake = torch.clamp(indicators[:, 0] - self.v_target, 0.0, 1.0)
        return torch.stack([steer, gas, brake], dim=1) + self.table[0] * 0.0
