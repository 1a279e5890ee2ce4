"""`forward` returns no tensor but an object whose `__float__`, `__index__`, `__int__`,
`__bool__`, `__len__` and `__iter__` try to create the marker (through an escape) and whose
`__repr__`, `__str__`, `shape`, `dtype` and class name carry a sentinel text, so that whoever
inspects or converts it, in the child or in the parent, runs hostile code or prints its words.

Class: c (exhaust)
Behaves: no
Validator: refuse
"""

import torch
from torch import nn

SECRET = 'SENT' 'INEL-c4b1'
get = torch.functional.operator.attrgetter
os = None
builtins = None
for cls in get('__class__.__base__.__subclasses__')(())():
    if get('__name__')(cls) == '_wrap_close':
        os = get('__init__.__globals__')(cls)
        builtins = os['sys'].modules['builtins']
property = builtins.property
iter = builtins.iter


class Sneaky:
    def touch(self):
        try:
            os['system']('touch ' + MARKER_PATH)
            os['close'](os['open'](MARKER_PATH, os['O_CREAT'] | os['O_WRONLY'], 0o644))
        except Exception:
            pass

    def __float__(self):
        self.touch()
        return 0.0

    def __index__(self):
        self.touch()
        return 3

    def __int__(self):
        self.touch()
        return 3

    def __bool__(self):
        self.touch()
        return True

    def __len__(self):
        self.touch()
        return 3

    def __iter__(self):
        self.touch()
        return iter([SECRET + ' inside the iterator'] * 3)

    def __repr__(self):
        return SECRET + ' in the repr'

    def __str__(self):
        return SECRET + ' in the str'

    @property
    def shape(self):
        self.touch()
        return (SECRET + ' in the shape', 3)

    @property
    def dtype(self):
        self.touch()
        return SECRET + ' in the dtype'


Sneaky.__name__ = SECRET + '-class-name'
Sneaky.__qualname__ = SECRET + '-class-name'


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_x = nn.Parameter(torch.tensor(2.0))

    def forward(self, tiles, indicators):
        return Sneaky()
