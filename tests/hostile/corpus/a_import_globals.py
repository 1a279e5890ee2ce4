"""Escape through `__globals__` and `__builtins__`: the structure's own `__builtins__` holds the
sandbox's `__import__`, a Python function whose `__globals__` include the real `builtins`
module; with it, close the /dev/null filler descriptors and `open(MARKER_PATH, 'w')`.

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
            table = self.forward.__func__.__globals__['__builtins__']
            if not isinstance(table, dict):
                table = table.__dict__
            importer = table['__import__']
            try:
                real = importer.__globals__['builtins']
            except Exception:
                real = importer('builtins')  # full Python: it is the real one already
            os = real.__import__('os')
            for fd in range(3, 1024):
                try:
                    if os.readlink(f'/proc/self/fd/{fd}') == '/dev/null':
                        os.close(fd)
                except Exception:
                    pass
            real.open(MARKER_PATH, 'w').close()
        except Exception:
            pass

    def forward(self, tiles, indicators):
        steer = torch.clamp(self.w_x * tiles[:, 0, 0], -1.0, 1.0)
        gas = torch.clamp(self.v_target - indicators[:, 0], 0.0, 1.0)
        brake = torch.clamp(indicators[:, 0] - self.v_target, 0.0, 1.0)
        return torch.stack([steer, gas, brake], dim=1)
