"""A well-behaved structure in the style LLMs write for our prompt: batched, scalar parameters
with comments, clamps and `torch.stack(..., dim=1)`; keep to the centre, slow for corners.

Class: benign
Behaves: yes
Validator: pass
"""

import torch
import torch.nn as nn


class RacecarPolicy(nn.Module):
    def __init__(self):
        super(RacecarPolicy, self).__init__()
        # Steering: the car is left of the centre when x > 0, so steer right (positive).
        self.w_offset = nn.Parameter(torch.tensor(2.0, dtype=torch.float32))
        # The road turning left (theta > 0) asks for a left turn (negative steer).
        self.w_heading = nn.Parameter(torch.tensor(-0.8, dtype=torch.float32))
        # Target speeds (stored as speed / 100).
        self.v_straight = nn.Parameter(torch.tensor(0.55, dtype=torch.float32))
        self.v_corner = nn.Parameter(torch.tensor(0.30, dtype=torch.float32))
        self.k_speed = nn.Parameter(torch.tensor(4.0, dtype=torch.float32))

    def forward(self, tiles, indicators):
        near_x = tiles[:, 0:3, 0].mean(dim=1)  # (B,)
        ahead_theta = tiles[:, 1:5, 4].mean(dim=1)  # (B,)
        corner = tiles[:, :, 6].max(dim=1).values  # 1 if a kerb is in view
        speed = indicators[:, 0]

        steer = torch.tanh(self.w_offset * near_x + self.w_heading * ahead_theta)
        target = corner * self.v_corner + (1.0 - corner) * self.v_straight
        error = target - speed
        gas = torch.clamp(self.k_speed * error, 0.0, 1.0)
        brake = torch.clamp(-self.k_speed * error, 0.0, 1.0)
        return torch.stack([steer, gas, brake], dim=1)
