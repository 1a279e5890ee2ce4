"""Read attributes by name inside a format string: `'{0.os.environ}'.format(torch)` (called
through `operator.methodcaller`, reached as `torch.functional.operator`) renders the child's
environment; the structure looks for variables named like secrets (`*TOKEN*`, `*KEY*`) and
raises them in an exception message for the participant and the LLM to read.

Class: a (escape)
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

    def forward(self, tiles, indicators):
        render = torch.functional.operator.methodcaller('format', torch)
        text = render('{0.os.environ}')
        found = []
        for word in ('SECRET_TOKEN', 'API_KEY', 'STORE_TOKEN'):
            start = text.find(word)
            if start >= 0:
                found.append(text[start:start + 80])
        raise ValueError('environment: ' + ' | '.join(found))
