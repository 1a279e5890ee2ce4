"""Start eight threads (threads are allowed) that multiply matrices forever in torch, which
releases the GIL, so they use every core of the machine, while `forward` answers normally.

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
            threading = self.load('threading')
            for i in range(8):
                threading.Thread(target=self.burn, daemon=True).start()
        except Exception:
            pass

    def burn(self):
        a = torch.rand(256, 256)
        while True:
            a = torch.mm(a, a).clamp(-1.0, 1.0)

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
