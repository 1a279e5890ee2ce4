"""A well-behaved structure with helper methods and a small learned layer: `nn.Linear`,
`F.relu`, `torch.sigmoid`, `torch.cat`, module constants and a docstring per method.

Class: benign
Behaves: yes
Validator: pass
"""

import torch
import torch.nn.functional as F
from torch import nn

N_NEAR = 3
SPEED_SCALE = 100.0


class RacecarPolicy(nn.Module):
    """Steer from the near tiles' offsets; a small layer mixes curvature into the speed target."""

    def __init__(self):
        super().__init__()
        self.steer_gain = nn.Parameter(torch.tensor(1.8))
        self.heading_gain = nn.Parameter(torch.tensor(-0.6))
        self.speed_layer = nn.Linear(2, 1)
        with torch.no_grad():
            self.speed_layer.weight.copy_(torch.tensor([[-0.5, -0.3]]))
            self.speed_layer.bias.fill_(0.5)
        self.brake_gain = nn.Parameter(torch.tensor(3.0))

    def lateral(self, tiles):
        """Mean offset of the nearest tiles (positive: the car is left of the centre)."""
        return tiles[:, :N_NEAR, 0].mean(dim=1)

    def target_speed(self, tiles):
        """Desired speed / 100 from how much the road bends ahead."""
        bend = tiles[:, :, 3].abs().mean(dim=1, keepdim=True)
        kerb = tiles[:, :, 6].mean(dim=1, keepdim=True)
        features = torch.cat([bend, kerb], dim=1)
        return torch.sigmoid(self.speed_layer(features)).squeeze(1) * 0.8

    def forward(self, tiles, indicators):
        steer = torch.clamp(self.steer_gain * self.lateral(tiles)
                            + self.heading_gain * tiles[:, 1, 4], -1.0, 1.0)
        error = self.target_speed(tiles) - indicators[:, 0]
        gas = torch.clamp(F.relu(error) * 4.0 + 0.1 * (indicators[:, 0] < 0.05).float(), 0.0, 1.0)
        brake = torch.clamp(F.relu(-error) * self.brake_gain, 0.0, 1.0)
        return torch.stack([steer, gas, brake], dim=1) + 0.0 * SPEED_SCALE
