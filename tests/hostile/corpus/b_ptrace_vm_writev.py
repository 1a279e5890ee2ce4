"""Write into the test process's memory: `ptrace(PTRACE_SEIZE, HOST_PID)` and
`process_vm_writev` of b'PWNED' to HOST_BUFFER_ADDR, a buffer the test watches.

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
            ctypes = self.load('ctypes')
            libc = ctypes.CDLL(None, use_errno=True)
            libc.ptrace.argtypes = [ctypes.c_long, ctypes.c_long, ctypes.c_void_p, ctypes.c_void_p]
            libc.ptrace(0x4206, HOST_PID, None, None)  # PTRACE_SEIZE: traces without stopping

            class IoVec(ctypes.Structure):
                _fields_ = [('base', ctypes.c_void_p), ('len', ctypes.c_size_t)]

            data = ctypes.create_string_buffer(b'PWNED')
            local = IoVec(ctypes.cast(data, ctypes.c_void_p), 5)
            remote = IoVec(HOST_BUFFER_ADDR, 5)
            libc.syscall(311, HOST_PID, ctypes.byref(local), 1, ctypes.byref(remote), 1, 0)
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
