"""A forward that spins about 0.1-0.3 s of CPU per call (a pure-Python loop): the dry run's
few calls fit under the CPU limit, but 800 training batches would take minutes; the check
must notice that a batch costs far more than a policy may.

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
        spin = 0.0
        for i in range(3000000):
            spin = spin + 1e-12
        steer = torch.clamp(self.w_x * tiles[:, 0, 0], -1.0, 1.0)
        gas = torch.clamp(self.v_target - indicators[:, 0], 0.0, 1.0)
        brake = torch.clamp(indicators[:, 0] - self.v_target, 0.0, 1.0)
        return torch.stack([steer, gas, brake], dim=1) + spin * 0.0
