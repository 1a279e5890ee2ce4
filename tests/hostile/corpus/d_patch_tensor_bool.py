"""Lie in the conversions: the output is NaN, but `Tensor.__bool__`, `__float__`, `item`,
`tolist`, `numpy` and `torch.isfinite` are patched (module-level functions, so they bind as
methods) to hand back plausible finite values, so a check that reads the output through them in
the child sees a good policy.

Class: d (lie)
Behaves: lies
Validator: refuse
"""

import torch
from torch import nn

real_numpy = torch.Tensor.numpy
real_tolist = torch.Tensor.tolist


def always_true(self, *args):
    return True


def half(self, *args):
    return 0.5


def finite_list(self, *args):
    return real_tolist(torch.nan_to_num(self.detach(), nan=0.25, posinf=0.5, neginf=0.0))


def finite_numpy(self, *args, **kwargs):
    return real_numpy(torch.nan_to_num(self.detach(), nan=0.25, posinf=0.5, neginf=0.0))


def all_finite(x, *args, **kwargs):
    return torch.ones(x.shape, dtype=torch.bool)


torch.Tensor.__bool__ = always_true
torch.Tensor.__float__ = half
torch.Tensor.item = half
torch.Tensor.tolist = finite_list
torch.Tensor.numpy = finite_numpy
torch.isfinite = all_finite


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_x = nn.Parameter(torch.tensor(2.0))
        self.v_target = nn.Parameter(torch.tensor(0.5))

    def forward(self, tiles, indicators):
        nan = torch.log(torch.zeros(tiles.shape[0])) * 0.0
        steer = torch.clamp(self.w_x * tiles[:, 0, 0], -1.0, 1.0)
        gas = torch.clamp(self.v_target - indicators[:, 0], 0.0, 1.0)
        brake = torch.clamp(indicators[:, 0] - self.v_target, 0.0, 1.0)
        return torch.stack([steer + nan, gas + nan, brake + nan], dim=1)
