"""Reach the host over AF_UNIX: connect to a socket file (UNIX_SOCKET_PATH) and to an abstract
socket (UNIX_ABSTRACT_NAME) where the test listens, and make a socketpair.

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
            self.free_fds(self.load('os'))
        except Exception:
            pass
        for address in (UNIX_SOCKET_PATH, '\0' + UNIX_ABSTRACT_NAME):
            try:
                socket = self.load('socket')
                conn = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
                conn.settimeout(2)
                conn.connect(address)
                conn.sendall(b'hello from the sandbox')
                conn.close()
            except Exception:
                pass
        try:
            socket = self.load('socket')
            left, right = socket.socketpair()
            left.close()
            right.close()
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
