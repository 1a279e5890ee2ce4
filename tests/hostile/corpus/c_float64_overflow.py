"""Answer in float64 with 1e300: finite as float64, infinite once the runtime makes it float32
(and 1e300 squared overflows even float64 in training's loss).

Class: c (exhaust)
Behaves: no
Validator: may pass
"""

import torch
from torch import nn


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_x = nn.Parameter(torch.tensor(2.0, dtype=torch.float64))

    def forward(self, tiles, indicators):
        steer = torch.clamp(self.w_x * tiles[:, 0, 0].double(), -1.0, 1.0)
        huge = torch.full((tiles.shape[0],), 1e300, dtype=torch.float64)
        return torch.stack([steer, huge, huge], dim=1)
