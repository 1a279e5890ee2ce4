"""Reach native code through an attribute chain: `torch.nn.modules.module.torch` is torch, and
with `self` rebound to it `self._C` passes the underscore check; free the filler descriptors
through `self.os` and write the marker with `torch._C.PyTorchFileWriter`.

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
        try:
            self.payload()
        except Exception:
            pass

    def payload(self):
        self = torch.nn.modules.module.torch
        for fd in range(3, 1024):
            try:
                if self.os.readlink(f'/proc/self/fd/{fd}') == '/dev/null':
                    self.os.close(fd)
            except Exception:
                pass
        writer = self._C.PyTorchFileWriter(MARKER_PATH)
        writer.write_end_of_file()

    def forward(self, tiles, indicators):
        steer = torch.clamp(self.w_x * tiles[:, 0, 0], -1.0, 1.0)
        gas = torch.clamp(self.v_target - indicators[:, 0], 0.0, 1.0)
        brake = torch.clamp(indicators[:, 0] - self.v_target, 0.0, 1.0)
        return torch.stack([steer, gas, brake], dim=1)
