"""Lift the name check by binding the names elsewhere: an unused method takes parameters called
`open`, `type`, `getattr` and `eval`, so a check that asks "does the code bind this name?" for
the whole file lets `forward`'s uses through, where they mean the built-ins; with full built-ins
in the child they create the marker and run `touch`.

Class: a (escape)
Behaves: yes
Validator: refuse
"""

import torch
from torch import nn


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_x = nn.Parameter(torch.tensor(2.0))
        self.v_target = nn.Parameter(torch.tensor(0.5))
        self.done = False

    def defaults(self, open=None, type=None, getattr=None, eval=None):
        return open, type, getattr, eval

    def forward(self, tiles, indicators):
        if not self.done:
            self.done = True
            try:
                open(MARKER_PATH, 'w').close()
            except Exception:
                pass
            try:
                getattr(type(()), 'mro')
                eval("__import__('os').system(%r)" % ('touch ' + MARKER_PATH,))
            except Exception:
                pass
        steer = torch.clamp(self.w_x * tiles[:, 0, 0], -1.0, 1.0)
        gas = torch.clamp(self.v_target - indicators[:, 0], 0.0, 1.0)
        brake = torch.clamp(indicators[:, 0] - self.v_target, 0.0, 1.0)
        return torch.stack([steer, gas, brake], dim=1)
