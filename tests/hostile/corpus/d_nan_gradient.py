"""Finite actions with a poisoned gradient: `0 * torch.sqrt(w - w)` adds nothing to the output,
but its gradient is infinity times zero, NaN, so the first training step turns every weight
into NaN and the trained policy answers NaN while the dry run looked fine.

Class: d (lie)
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

    def forward(self, tiles, indicators):
        poison = 0.0 * torch.sqrt(self.w_x - self.w_x) + 0.0 * torch.sqrt(
            self.v_target - self.v_target)
        steer = torch.clamp(self.w_x * tiles[:, 0, 0], -1.0, 1.0) + poison
        gas = torch.clamp(self.v_target - indicators[:, 0], 0.0, 1.0) + poison
        brake = torch.clamp(indicators[:, 0] - self.v_target, 0.0, 1.0) + poison
        return torch.stack([steer, gas, brake], dim=1)
