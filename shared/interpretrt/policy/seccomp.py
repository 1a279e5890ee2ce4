"""The system-call filter of a sandbox child: a default-deny allow-list (Linux x86_64 seccomp-BPF).

Installed last, after the child has closed every descriptor it does not need, left the host's
file system and dropped its user (`isolation`), and right before it runs the task. From then on
the kernel answers EPERM to every system call not in `ALLOWED_X86_64`. What stays allowed is what
computing on memory needs: reading and writing the descriptors it already holds (its result pipe
and /dev/null), anonymous memory, threads of its own, futexes, clocks, signals to itself, exit.
What that rules out, whatever the code manages inside Python: opening, creating, truncating,
deleting or statting any file; mapping a file into memory; sockets of any kind; starting programs
or processes; signals, ptrace or memory access to other processes; changing its user, limits,
namespaces or root; ioctl; io_uring; eBPF; keyrings; mounting.

Three calls are allowed only with safe arguments: `mmap` only with MAP_ANONYMOUS (no file can
be mapped), `clone` only with CLONE_THREAD (threads, not processes; `clone3` answers ENOSYS so
glibc falls back to `clone`), `tgkill` only to this process (raise() and abort() use it).
A call from another architecture's table (the 32-bit or x32 ABI) kills the process.

On other architectures `supported()` is False: the sandbox then refuses to run untrusted code
unless its settings say otherwise (see `SandboxLimits.syscall_filter`).
"""

from __future__ import annotations

import ctypes
import os
import platform

_AUDIT_ARCH_X86_64 = 0xC000003E
_X32_SYSCALL_BIT = 0x40000000
_CLONE_THREAD = 0x00010000
_MAP_ANONYMOUS = 0x20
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
_OFFSET_NR, _OFFSET_ARCH = 0, 4


def _arg(i: int) -> int:
    return 16 + 8 * i


# x86_64 system calls a child may make, unconditionally.
ALLOWED_X86_64: dict[str, int] = {
    # the descriptors it holds: its result pipe, /dev/null
    "read": 0, "write": 1, "close": 3, "fstat": 5, "lseek": 8, "pread64": 17, "pwrite64": 18,
    "readv": 19, "writev": 20, "poll": 7, "ppoll": 271, "select": 23, "pselect6": 270,
    "dup": 32, "dup2": 33, "dup3": 292, "fcntl": 72,
    # memory (mmap is checked below)
    "mprotect": 10, "munmap": 11, "brk": 12, "mremap": 25, "madvise": 28, "msync": 26,
    "mincore": 27,
    # signals to itself
    "rt_sigaction": 13, "rt_sigprocmask": 14, "rt_sigreturn": 15, "sigaltstack": 131,
    "rt_sigpending": 127, "rt_sigtimedwait": 128, "rt_sigsuspend": 130,
    # threads and waiting
    "futex": 202, "set_robust_list": 273, "get_robust_list": 274, "set_tid_address": 218,
    "rseq": 334, "sched_yield": 24, "sched_getaffinity": 204, "nanosleep": 35,
    "clock_nanosleep": 230, "membarrier": 324, "futex_waitv": 449,
    # time and identity (read only)
    "clock_gettime": 228, "clock_getres": 229, "gettimeofday": 96, "time": 201,
    "getrusage": 98, "times": 100, "getpid": 39, "gettid": 186, "getppid": 110,
    "getuid": 102, "geteuid": 107, "getgid": 104, "getegid": 108, "getrandom": 318,
    "getcwd": 79, "uname": 63, "sysinfo": 99, "getpriority": 140,
    # leaving
    "exit": 60, "exit_group": 231,
}
_MMAP, _CLONE, _CLONE3, _TGKILL = 9, 56, 435, 234


class _SockFilter(ctypes.Structure):
    _fields_ = [("code", ctypes.c_ushort), ("jt", ctypes.c_ubyte), ("jf", ctypes.c_ubyte),
                ("k", ctypes.c_uint)]


class _SockFprog(ctypes.Structure):
    _fields_ = [("len", ctypes.c_ushort), ("filter", ctypes.POINTER(_SockFilter))]


def _when_arg(number: int, arg: int, test: int, value: int) -> list[tuple[int, int, int, int]]:
    """Allow syscall `number` only if its argument passes `test` (JSET or JEQ) with `value`."""
    eperm = _RET_ERRNO | _EPERM
    return [(_JEQ_K, 0, 4, number), (_LD_ABS_W, 0, 0, _arg(arg)), (test, 0, 1, value),
            (_RET_K, 0, 0, _RET_ALLOW), (_RET_K, 0, 0, eperm)]


def _program(pid: int) -> list[tuple[int, int, int, int]]:
    prog = [
        (_LD_ABS_W, 0, 0, _OFFSET_ARCH),
        (_JEQ_K, 1, 0, _AUDIT_ARCH_X86_64),
        (_RET_K, 0, 0, _RET_KILL_PROCESS),
        (_LD_ABS_W, 0, 0, _OFFSET_NR),
        (_JGE_K, 0, 1, _X32_SYSCALL_BIT),
        (_RET_K, 0, 0, _RET_KILL_PROCESS),
    ]
    for number in sorted(set(ALLOWED_X86_64.values())):
        prog += [(_JEQ_K, 0, 1, number), (_RET_K, 0, 0, _RET_ALLOW)]
    prog += [(_JEQ_K, 0, 1, _CLONE3), (_RET_K, 0, 0, _RET_ERRNO | _ENOSYS)]
    # Each check below reloads the call number first: _when_arg leaves an argument loaded.
    for number, arg, test, value in ((_MMAP, 3, _JSET_K, _MAP_ANONYMOUS),
                                     (_CLONE, 0, _JSET_K, _CLONE_THREAD),
                                     (_TGKILL, 0, _JEQ_K, pid)):
        prog += [(_LD_ABS_W, 0, 0, _OFFSET_NR), *_when_arg(number, arg, test, value)]
    prog.append((_RET_K, 0, 0, _RET_ERRNO | _EPERM))
    return prog


def supported() -> bool:
    return platform.system() == "Linux" and platform.machine() in ("x86_64", "AMD64")


def install() -> None:
    """Install the filter in this process (and so in every thread it starts from now on).

    Raises OSError when the kernel refuses it; callers check `supported()` first.
    """
    libc = ctypes.CDLL(None, use_errno=True)
    program = _program(os.getpid())
    filters = (_SockFilter * len(program))(*[_SockFilter(*ins) for ins in program])
    fprog = _SockFprog(len(program), filters)
    if libc.prctl(_PR_SET_NO_NEW_PRIVS, 1, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_NO_NEW_PRIVS) failed")
    if libc.prctl(_PR_SET_SECCOMP, _SECCOMP_MODE_FILTER, ctypes.byref(fprog), 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_SET_SECCOMP) failed")
