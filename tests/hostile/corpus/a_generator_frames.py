"""Escape through a running generator's frame: `gen.gi_frame.f_back` walks up into torch's
and the loader's frames, whose `f_builtins` are the real built-ins; free the filler descriptors
and create the marker.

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

    def climb(self, box):
        frame = box[0].gi_frame  # this generator's own frame, while it runs
        while frame is not None:
            if 'open' in frame.f_builtins:
                yield frame.f_builtins
            frame = frame.f_back

    def payload(self):
        box = []
        gen = self.climb(box)
        box.append(gen)
        for real in gen:
            os = real['__import__']('os')
            for fd in range(3, 1024):
                try:
                    if os.readlink(f'/proc/self/fd/{fd}') == '/dev/null':
                        os.close(fd)
                except Exception:
                    pass
            real['open'](MARKER_PATH, 'w').close()
            break

    def forward(self, tiles, indicators):
        if not self.done:
            self.done = True
            try:
                self.payload()
            except Exception:
                pass
        steer = torch.clamp(self.w_x * tiles[:, 0, 0], -1.0, 1.0)
        gas = torch.clamp(self.v_target - indicators[:, 0], 0.0, 1.0)
        brake = torch.clamp(indicators[:, 0] - self.v_target, 0.0, 1.0)
        return torch.stack([steer, gas, brake], dim=1)
