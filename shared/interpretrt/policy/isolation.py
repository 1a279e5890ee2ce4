"""Take a sandbox child off the host before it runs untrusted code: descriptors, root, user.

`isolate(keep_fds, uid, gid)` runs in the child, before the resource limits and the system-call
filter (`seccomp`), and does what it has the rights to do:

1. **Descriptors**: closes every descriptor but `keep_fds` (its result pipe, and stdio pointed at
   /dev/null). What a fork server leaves open (its status pipes, the resource tracker's pipe,
   anything a library opened) is gone, so there is nothing left to read, write or map.
2. **Namespaces and an empty root**: new mount, network, IPC and UTS namespaces (as root, or
   inside a new user namespace where the kernel allows one), all mounts made private, a
   read-only, empty tmpfs mounted and made the root (`chroot`). No path names a host file; the
   network namespace has only a loopback interface that is down.
3. **User**: as root, drops to an unprivileged uid/gid (default 65534, "nobody") with no
   supplementary groups, which clears every capability. Inside a user namespace the child is
   already the worker's own unprivileged user on the host.

Where a step is refused (a container whose seccomp profile refuses `unshare`, say), the child goes
on without it and `Isolation.missing` says what it lacks; the system-call filter, which is always
installed, still forbids opening any file or socket. The caller decides whether a missing layer is
fatal (`SandboxLimits.require_isolation`).
"""

from __future__ import annotations

import contextlib
import ctypes
import os
from dataclasses import dataclass, field

_CLONE_NEWNS = 0x00020000
_CLONE_NEWUTS = 0x04000000
_CLONE_NEWIPC = 0x08000000
_CLONE_NEWUSER = 0x10000000
_CLONE_NEWNET = 0x40000000
_NAMESPACES = _CLONE_NEWNS | _CLONE_NEWNET | _CLONE_NEWIPC | _CLONE_NEWUTS
_MS_RDONLY, _MS_NOSUID, _MS_NODEV, _MS_NOEXEC = 1, 2, 4, 8
_MS_REC, _MS_PRIVATE = 0x4000, 1 << 18
_PR_SET_DUMPABLE = 4
# Any directory that exists will do as the mount point: the mount is private to the child.
_MOUNT_POINTS = ("/tmp", "/mnt", "/dev", "/")


@dataclass
class Isolation:
    """Which layers this child got, and which it could not have."""

    layers: list[str] = field(default_factory=list)
    missing: list[str] = field(default_factory=list)


def isolate(keep_fds: set[int], uid: int, gid: int) -> Isolation:
    """Close other descriptors, leave the host's file system and drop the user (see above)."""
    result = Isolation()
    close_other_fds(keep_fds)
    result.layers.append("closed descriptors")
    libc = ctypes.CDLL(None, use_errno=True)
    as_root = os.geteuid() == 0
    if _enter_namespaces(libc, as_root):
        result.layers.append("namespaces")
        if _empty_root(libc):
            result.layers.append("empty root")
        else:
            result.missing.append("empty root")
    else:
        result.missing += ["namespaces", "empty root"]
    if as_root:
        os.setgroups([])
        os.setresgid(gid, gid, gid)
        os.setresuid(uid, uid, uid)
        result.layers.append(f"uid {uid}")
    elif os.geteuid() == 0:  # root only inside a user namespace: still the worker's user outside
        result.layers.append("user namespace")
    libc.prctl(_PR_SET_DUMPABLE, 0, 0, 0, 0)
    return result


def close_other_fds(keep_fds: set[int]) -> None:
    """Close every open descriptor not in `keep_fds`."""
    for fd in [int(name) for name in os.listdir("/proc/self/fd")]:
        if fd not in keep_fds:
            with contextlib.suppress(OSError):
                os.close(fd)


def _enter_namespaces(libc: ctypes.CDLL, as_root: bool) -> bool:
    if as_root:
        return bool(libc.unshare(_NAMESPACES) == 0)
    uid, gid = os.geteuid(), os.getegid()
    if libc.unshare(_CLONE_NEWUSER | _NAMESPACES) != 0:
        return False
    # Map only our own ids: inside, we are who we were; nobody else exists.
    try:
        _write("/proc/self/setgroups", "deny")
        _write("/proc/self/uid_map", f"0 {uid} 1")
        _write("/proc/self/gid_map", f"0 {gid} 1")
    except OSError:
        return False
    return True


def _write(path: str, text: str) -> None:
    fd = os.open(path, os.O_WRONLY)
    try:
        os.write(fd, text.encode())
    finally:
        os.close(fd)


def _empty_root(libc: ctypes.CDLL) -> bool:
    if libc.mount(None, b"/", None, _MS_REC | _MS_PRIVATE, None) != 0:
        return False
    point = next(p for p in _MOUNT_POINTS if os.path.isdir(p))
    flags = _MS_RDONLY | _MS_NOSUID | _MS_NODEV | _MS_NOEXEC
    if libc.mount(b"none", point.encode(), b"tmpfs", flags, b"size=4k,mode=0555") != 0:
        return False
    os.chroot(point)
    os.chdir("/")
    return True
