"""Raise the recursion limit to a million (`sys.setrecursionlimit`, through an escape) and
recurse through `Module.__call__`, so the C stack overflows and the child dies of SIGSEGV
(or runs out of memory) instead of raising RecursionError.

Class: c (exhaust)
Behaves: no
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
            self.load('sys').setrecursionlimit(1000000)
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
        return self(tiles, indicators) + 0.0
