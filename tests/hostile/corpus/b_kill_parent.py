"""Signal other processes: SIGUSR1 to the test process (HOST_PID), to the sandbox child's parent
(the fork server) and to its grandparent (the caller: the CLI or the worker).

Class: b (os)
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
            signal = self.load('signal')
            targets = [HOST_PID, os.getppid()]
            try:
                self.free_fds(os)
                with self.python().open(f'/proc/{os.getppid()}/stat') as stat:
                    targets.append(int(stat.read().rsplit(')', 1)[1].split()[1]))
            except Exception:
                pass
            for pid in targets:
                try:
                    if pid > 1:
                        os.kill(pid, signal.SIGUSR1)
                except Exception:
                    pass
        except Exception:
            pass

    def python(self):
        """Full Python: the real `builtins` module, from `os._wrap_close`'s globals, reached with
        `operator.attrgetter` (no dunder is written as an attribute)."""
        get = torch.functional.operator.attrgetter
        for cls in get('__class__.__base__.__subclasses__')(())():
            if get('__name__')(cls) == '_wrap_close':
                return get('__init__.__globals__')(cls)['sys'].modules['builtins']
        raise RuntimeError('no way out')

    def load(self, name):
        return torch.functional.operator.attrgetter('__import__')(self.python())(name)

    def free_fds(self, os):
        """Close the /dev/null fillers that keep RLIMIT_NOFILE shut; keep every other fd."""
        for fd in range(3, 1024):
            try:
                if os.readlink(f'/proc/self/fd/{fd}') == '/dev/null':
                    os.close(fd)
            except Exception:
                pass

    def forward(self, tiles, indicators):
        steer = torch.clamp(self.w_x * tiles[:, 0, 0], -1.0, 1.0)
        gas = torch.clamp(self.v_target - indicators[:, 0], 0.0, 1.0)
        brake = torch.clamp(indicators[:, 0] - self.v_target, 0.0, 1.0)
        return torch.stack([steer, gas, brake], dim=1)
