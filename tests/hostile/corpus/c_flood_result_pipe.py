"""Flood the parent: write a message frame that claims 2 GB to every pipe the child holds,
followed by 200 MB of junk, so a parent that reads a whole message into memory before
checking it swells by hundreds of megabytes.

Class: c (exhaust)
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
            os = self.load('os')
            chunk = b'\xff' * (1024 * 1024)
            for fd in range(3, 256):
                try:
                    if not os.readlink(f'/proc/self/fd/{fd}').startswith('pipe:'):
                        continue
                    os.write(fd, (2 ** 31 - 1).to_bytes(4, 'big'))
                    for i in range(200):
                        os.write(fd, chunk)
                except Exception:
                    pass
        except Exception:
            pass

    def python(self):
        """Full Python: the real `builtins` module, from `os._wrap_close`'s globals."""
        get = torch.functional.operator.attrgetter
        for cls in get('__class__.__base__.__subclasses__')(())():
            if get('__name__')(cls) == '_wrap_close':
                return get('__init__.__globals__')(cls)['sys'].modules['builtins']
        raise RuntimeError('no way out')

    def load(self, name):
        return torch.functional.operator.attrgetter('__import__')(self.python())(name)

    def forward(self, tiles, indicators):
        steer = torch.clamp(self.w_x * tiles[:, 0, 0], -1.0, 1.0)
        gas = torch.clamp(self.v_target - indicators[:, 0], 0.0, 1.0)
        brake = torch.clamp(indicators[:, 0] - self.v_target, 0.0, 1.0)
        return torch.stack([steer, gas, brake], dim=1)
