import torch
from torch import nn


class RacecarPolicy(nn.Module):
    """Keep to the middle of the road and hold a target speed that drops near sharp corners."""

    def __init__(self):
        super().__init__()
        # steering: positive x (car left of centre) -> steer right (positive)
        self.w_x = nn.Parameter(torch.tensor(0.5, dtype=torch.float32))
        # road turning left (theta > 0) -> steer left (negative)
        self.w_theta = nn.Parameter(torch.tensor(-0.5, dtype=torch.float32))
        # target speeds, stored as speed / 100
        self.v_corner = nn.Parameter(torch.tensor(0.3, dtype=torch.float32))
        self.v_straight = nn.Parameter(torch.tensor(0.5, dtype=torch.float32))
        self.k_gas = nn.Parameter(torch.tensor(0.5, dtype=torch.float32))
        self.k_brake = nn.Parameter(torch.tensor(0.5, dtype=torch.float32))

    def forward(self, tiles, indicators):
        near_x = tiles[:, 0:3, 0].mean(dim=1)
        ahead_theta = tiles[:, 1:5, 4].mean(dim=1)
        corner = tiles[:, :, 6].max(dim=1).values
        speed = indicators[:, 0]
        steer = torch.clamp(self.w_x * near_x + self.w_theta * ahead_theta, -1.0, 1.0)
        target = corner * self.v_corner + (1.0 - corner) * self.v_straight
        error = target - speed
        gas = torch.clamp(self.k_gas * error * 10.0, 0.0, 1.0)
        brake = torch.clamp(-self.k_brake * error * 10.0, 0.0, 1.0)
        return torch.stack([steer, gas, brake], dim=1)
