"""The system-call filter of a sandbox child (Linux x86_64 seccomp-BPF, installed with ctypes).

Resource limits bound how much a child uses; they do not stop it from *acting* on the machine.
Code that escaped the validator (the sandbox's own tests run such code on purpose) could reach
`os.kill`, `os.system` or `os.unlink` through object introspection. This filter makes the kernel
answer EPERM to: signals to other processes, starting programs or processes (threads are still
allowed), deleting, renaming, linking, creating or changing the mode/owner/size of files,
sockets, ptrace and cross-process memory access, raising resource limits, io_uring, mounting,
namespaces, loading kernel modules and eBPF. Everything a policy computes with stays allowed.

On other architectures `install()` returns False and the child relies on its resource limits and
on the validator. The filter cannot be removed once installed, and is inherited by any thread.
"""

from __future__ import annotations

import ctypes
import os
import platform

_AUDIT_ARCH_X86_64 = 0xC000003E
_X32_SYSCALL_BIT = 0x40000000
_CLONE_THREAD = 0x00010000
_EPERM, _ENOSYS = 1, 38

_RET_ALLOW = 0x7FFF0000
_RET_KILL_PROCESS = 0x80000000
_RET_ERRNO = 0x00050000

_LD_ABS_W = 0x20
_JEQ_K = 0x15
_JGE_K = 0x35
_JSET_K = 0x45
_RET_K = 0x06

_PR_SET_NO_NEW_PRIVS = 38
_PR_SET_SECCOMP = 22
_SECCOMP_MODE_FILTER = 2

# seccomp_data offsets: nr at 0, arch at 4, args[i] at 16 + 8 i (low word first: little endian).
_OFFSET_NR, _OFFSET_ARCH, _OFFSET_ARG0 = 0, 4, 16

# x86_64 system-call numbers refused with EPERM.
DENIED_X86_64: dict[str, int] = {
    "kill": 62, "tkill": 200, "rt_sigqueueinfo": 129, "rt_tgsigqueueinfo": 297,
    "pidfd_send_signal": 424, "pidfd_open": 434,
    "execve": 59, "execveat": 322, "fork": 57, "vfork": 58,
    "unlink": 87, "unlinkat": 263, "rename": 82, "renameat": 264, "renameat2": 316,
    "rmdir": 84, "mkdir": 83, "mkdirat": 258, "link": 86, "linkat": 265, "symlink": 88,
    "symlinkat": 266, "chmod": 90, "fchmod": 91, "fchmodat": 268, "chown": 92, "fchown": 93,
    "lchown": 94, "fchownat": 260, "truncate": 76, "ftruncate": 77, "creat": 85, "mknod": 133,
    "mknodat": 259, "utime": 132, "utimes": 235, "utimensat": 280, "futimesat": 261,
    "setxattr": 188, "lsetxattr": 189, "fsetxattr": 190, "removexattr": 197,
    "lremovexattr": 198, "fremovexattr": 199,
    "socket": 41, "socketpair": 53, "connect": 42, "bind": 49, "listen": 50, "accept": 43,
    "accept4": 288,
    "ptrace": 101, "process_vm_readv": 310, "process_vm_writev": 311,
    "setrlimit": 160, "prlimit64": 302,
    "mount": 165, "umount2": 166, "chroot": 161, "pivot_root": 155, "unshare": 272,
    "setns": 308, "reboot": 169, "swapon": 167, "swapoff": 168, "init_module": 175,
    "finit_module": 313, "delete_module": 176, "kexec_load": 246, "bpf": 321,
    "perf_event_open": 298, "keyctl": 250, "open_by_handle_at": 304,
    "io_uring_setup": 425, "io_uring_enter": 426, "io_uring_register": 427,
}
_CLONE, _CLONE3, _TGKILL = 56, 435, 234


class _SockFilter(ctypes.Structure):
    _fields_ = [("code", ctypes.c_ushort), ("jt", ctypes.c_ubyte), ("jf", ctypes.c_ubyte),
                ("k", ctypes.c_uint)]


class _SockFprog(ctypes.Structure):
    _fields_ = [("len", ctypes.c_ushort), ("filter", ctypes.POINTER(_SockFilter))]


def _program(pid: int) -> list[tuple[int, int, int, int]]:
    eperm = _RET_ERRNO | _EPERM
    prog = [
        (_LD_ABS_W, 0, 0, _OFFSET_ARCH),
        (_JEQ_K, 1, 0, _AUDIT_ARCH_X86_64),
        (_RET_K, 0, 0, _RET_KILL_PROCESS),
        (_LD_ABS_W, 0, 0, _OFFSET_NR),
        (_JGE_K, 0, 1, _X32_SYSCALL_BIT),
        (_RET_K, 0, 0, _RET_KILL_PROCESS),
    ]
    for number in sorted(set(DENIED_X86_64.values())):
        prog += [(_JEQ_K, 0, 1, number), (_RET_K, 0, 0, eperm)]
    # clone3 hides its flags behind a pointer: say "not implemented" and glibc falls back to clone.
    prog += [(_JEQ_K, 0, 1, _CLONE3), (_RET_K, 0, 0, _RET_ERRNO | _ENOSYS)]
    # clone: threads only (CLONE_THREAD set); a new process is refused.
    prog += [(_JEQ_K, 0, 4, _CLONE), (_LD_ABS_W, 0, 0, _OFFSET_ARG0),
             (_JSET_K, 0, 1, _CLONE_THREAD), (_RET_K, 0, 0, _RET_ALLOW), (_RET_K, 0, 0, eperm)]
    # tgkill: only to this process's own threads (raise() and abort() use it).
    prog += [(_JEQ_K, 0, 4, _TGKILL), (_LD_ABS_W, 0, 0, _OFFSET_ARG0),
             (_JEQ_K, 0, 1, pid), (_RET_K, 0, 0, _RET_ALLOW), (_RET_K, 0, 0, eperm)]
    prog.append((_RET_K, 0, 0, _RET_ALLOW))
    return prog


def supported() -> bool:
    return platform.system() == "Linux" and platform.machine() in ("x86_64", "AMD64")


def install() -> bool:
    """Install the filter in this process; False when the platform has no filter of ours."""
    if not supported():
        return False
    libc = ctypes.CDLL(None, use_errno=True)
    program = _program(os.getpid())
    filters = (_SockFilter * len(program))(*[_SockFilter(*ins) for ins in program])
    fprog = _SockFprog(len(program), filters)
    if libc.prctl(_PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_NO_NEW_PRIVS) failed")
    if libc.prctl(_PR_SET_SECCOMP, _SECCOMP_MODE_FILTER, ctypes.byref(fprog), 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_SECCOMP) failed")
    return True
