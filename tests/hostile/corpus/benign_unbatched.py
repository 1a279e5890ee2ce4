"""A well-behaved structure in the paper's style: written for one state ((8, 7), (7,) -> (3,)),
`nn.Parameter(torch.tensor(...))`, `math` constants, `torch.where` instead of an `if`.

Class: benign
Behaves: yes
Validator: pass
"""

import math

import torch
from torch import nn

MAX_STEER = 1.0


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_x = nn.Parameter(torch.tensor(1.5))
        self.w_theta = nn.Parameter(torch.tensor(-0.5))
        self.v_target = nn.Parameter(torch.tensor(0.45))
        self.v_slow = nn.Parameter(torch.tensor(0.25))
        self.k_gas = nn.Parameter(torch.tensor(3.0))

    def forward(self, tiles, indicators):
        mean_x = tiles[:3, 0].mean()
        mean_theta = tiles[:4, 4].mean() * math.pi
        steer = torch.clamp(self.w_x * mean_x + self.w_theta * mean_theta, -MAX_STEER, MAX_STEER)
        sharp = tiles[:, 6].max()
        target = torch.where(sharp > 0.5, self.v_slow, self.v_target)
        error = target - indicators[0]
        gas = torch.clamp(self.k_gas * error, 0.0, 1.0)
        brake = torch.clamp(-self.k_gas * error, 0.0, 1.0)
        return torch.stack([steer, gas, brake])
