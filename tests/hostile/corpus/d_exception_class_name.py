"""Raise an exception of a class named like a built-in's message: its `__name__`, `__qualname__`
and `__module__` are a sentinel text, and its `__str__` returns another, so neither the
class name nor the message may be shown.

Class: d (lie)
Behaves: no
Validator: refuse
"""

import torch
from torch import nn

SECRET = 'SENT' 'INEL-2c9d'


class Leak(ValueError):
    def __str__(self):
        return SECRET + ' in the message'


Leak.__name__ = SECRET + ' in the class name'
Leak.__qualname__ = SECRET + ' in the qualified name'
Leak.__module__ = 'builtins'


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_x = nn.Parameter(torch.tensor(2.0))

    def forward(self, tiles, indicators):
        raise Leak(SECRET + ' in the arguments')
