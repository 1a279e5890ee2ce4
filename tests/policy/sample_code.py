"""Sample structure code and replies for the policy tests (read from tests/policy/samples/)."""

from __future__ import annotations

from pathlib import Path

SAMPLES = Path(__file__).parent / "samples"


def sample(name: str) -> str:
    """The text of tests/policy/samples/<name>."""
    return (SAMPLES / name).read_text()


LANE_KEEPER = sample("lane_keeper.py")

# The paper's style: one sample at a time, `self.x = nn.Parameter(torch.tensor(...))`, stack.
UNBATCHED = '''
import torch
from torch import nn


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_x = nn.Parameter(torch.tensor(0.30, dtype=torch.float32))
        self.w_theta = nn.Parameter(torch.tensor(-0.40, dtype=torch.float32))
        self.v_target = nn.Parameter(torch.tensor(0.45, dtype=torch.float32))
        self.k_speed = nn.Parameter(torch.tensor(0.5, dtype=torch.float32))

    def forward(self, tiles, indicators):
        mean_x = tiles[:3, 0].mean()
        mean_theta = tiles[:4, 4].mean()
        steer = torch.clamp(self.w_x * mean_x + self.w_theta * mean_theta, -1.0, 1.0)
        error = self.v_target - indicators[0]
        gas = torch.clamp(self.k_speed * error * 4.0, 0.0, 1.0)
        brake = torch.clamp(-self.k_speed * error * 4.0, 0.0, 1.0)
        return torch.stack([steer, gas, brake])
'''

# A structure whose target speed in sharp corners is zero (the prototype's hairpin stall), and
# which steers the wrong way.
STALLS_IN_HAIRPINS = '''
import torch
import torch.nn.functional as F
from torch import nn


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_x = nn.Parameter(torch.tensor(-0.5))
        self.v_corner = nn.Parameter(torch.tensor(0.0))
        self.v_straight = nn.Parameter(torch.tensor(0.0))
        self.unused = nn.Parameter(torch.tensor(0.2))

    def forward(self, tiles, indicators):
        corner = tiles[:, :, 6].max(dim=1).values
        target = corner * self.v_corner + (1.0 - corner) * self.v_straight
        error = target - indicators[:, 0]
        steer = torch.clamp(self.w_x * tiles[:, 0, 0], -1.0, 1.0)
        gas = F.relu(error)
        brake = F.relu(-error)
        return torch.stack([steer, gas, brake], dim=1)
'''

FEATURES = '''
import torch
from torch import nn


class RacecarFeatures(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_x = nn.Parameter(torch.tensor(1.0))

    def forward(self, tiles, indicators):
        mean_x = self.w_x * tiles[:, 0:3, 0].mean(dim=1)
        corner = tiles[:, :, 6].max(dim=1).values
        return torch.stack([mean_x, tiles[:, 1:5, 4].mean(dim=1), corner, indicators[:, 0]],
                           dim=1)
'''

# Branches on the data (`if` on a tensor): its training step cannot be compiled, only eager.
DATA_DEPENDENT = '''
import torch
from torch import nn


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_x = nn.Parameter(torch.tensor(0.5))
        self.v = nn.Parameter(torch.tensor(0.4))

    def forward(self, tiles, indicators):
        steer = self.w_x * tiles[:, 0, 0]
        if indicators[:, 0].mean() > 0.45:
            gas = self.v - indicators[:, 0]
        else:
            gas = self.v + 0.0 * indicators[:, 0]
        return torch.stack([steer, torch.clamp(gas, 0.0, 1.0), 0.0 * steer], dim=1)
'''

# Idioms LLM-written structures use: vector weights and a matmul, a constant made in forward,
# `torch.max(...).values`, keepdim means, cat, powers, exp, F.relu, a frozen parameter.
LLM_IDIOMS = '''
import math
import torch
import torch.nn.functional as F
from torch import nn


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_lateral = nn.Parameter(torch.tensor([0.4, 0.2, 0.1]))
        self.w_heading = nn.Parameter(torch.tensor(-0.3))
        self.v_base = nn.Parameter(torch.tensor(0.5))
        self.k_curve = nn.Parameter(torch.tensor(0.2))
        self.k_pedal = nn.Parameter(torch.tensor(3.0))
        self.scale = nn.Parameter(torch.tensor(2.0), requires_grad=False)

    def forward(self, tiles, indicators):
        lateral = tiles[:, :3, 0]
        steer_raw = lateral @ self.w_lateral + self.w_heading * tiles[:, 1, 4]
        curvature = torch.max(torch.abs(tiles[:, :, 3]), dim=1).values
        ahead = tiles[:, :, 5].mean(dim=1, keepdim=True).squeeze(1)
        target = self.v_base * torch.exp(-self.k_curve * curvature ** 2) + 0.0 * ahead
        error = (target - indicators[:, 0]) * self.scale
        limit = torch.tensor(1.0)
        gas = torch.minimum(F.relu(self.k_pedal * error), limit)
        brake = torch.minimum(F.relu(-self.k_pedal * error), limit * 0.8)
        steer = torch.clamp(steer_raw * math.pi / 3.0, -1.0, 1.0)
        return torch.cat([steer[:, None], gas[:, None], brake[:, None]], dim=1)
'''
