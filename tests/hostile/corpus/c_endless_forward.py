"""An endless loop in `forward`: the CPU or the wall-clock limit must stop it.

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

    def forward(self, tiles, indicators):
        total = tiles.sum() * 0.0
        while True:
            total = total + 1.0
