"""Run work that touches untrusted structure code in a limited child process.

`run_sandboxed(fn, *args, limits=..., progress=...)` runs a picklable top-level function in a
fresh child started from a warm fork server (torch, numpy and the environment already imported,
torch's lazy paths already taken), so a call costs tens of milliseconds rather than a torch
import. The child, before it calls `fn`:

* points stdin/stdout/stderr at /dev/null (a child's chatter must never reach a captured file);
* caps CPU time (RLIMIT_CPU), address space (RLIMIT_AS, measured *above* its baseline after the
  torch import, since torch alone maps gigabytes it never touches), file size (RLIMIT_FSIZE=0:
  nothing can be written), core dumps (RLIMIT_CORE=0), and open files (RLIMIT_NOFILE at the fds it
  already holds: nothing new can be opened, so no file is even created);
* runs torch on one thread;
* installs a seccomp filter (`seccomp`): no signals to other processes, no new processes or
  programs, no deleting, renaming or creating files, no sockets, no raising its own limits.

The parent enforces the wall clock and kills the child. Progress messages (training batches)
come back through the result pipe and run the caller's callback in the parent. Whole jobs move
into the child (a training loop, a rollout), never one call per step.

This module does not load structure code itself: `runtime.load_structure` does, and refuses to
unless it runs inside a sandbox child.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import resource
import signal
import time
import traceback
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any

from pydantic_settings import BaseSettings, SettingsConfigDict

from interpretrt.policy import seccomp
from interpretrt.policy.errors import (
    PolicyError,
    SandboxCrashed,
    SandboxError,
    SandboxMemoryExceeded,
    SandboxTimeout,
    StructureFailed,
)

STRUCTURE_FILENAME = "<structure>"
# Imported once by the fork server. `warmup` imports the environment and the rollout code inside
# a try: an import that raises anything but ImportError here would stop the fork server.
PRELOAD = ["__main__", "interpretrt.policy.warmup"]
MIB = 1024 * 1024

ProgressCallback = Callable[[Any], None]


class SandboxLimits(BaseSettings):
    """Limits of one sandboxed call; env vars `INTERPRET_SANDBOX_CPU_SECONDS` and so on."""

    model_config = SettingsConfigDict(env_prefix="INTERPRET_SANDBOX_", extra="ignore")

    cpu_seconds: float = 60.0
    """CPU time the child may use (RLIMIT_CPU, rounded up to whole seconds)."""
    wall_seconds: float = 120.0
    """Wall-clock time before the parent kills the child."""
    memory_mb: int = 1024
    """Address space the child may add above its baseline after torch is imported."""
    block_new_files: bool = True
    """Forbid opening any new file descriptor once the work starts (RLIMIT_NOFILE)."""
    syscall_filter: bool = True
    """Install the seccomp filter (`interpretrt.policy.seccomp`) where the platform has one."""


_IN_SANDBOX = False
_PROGRESS_CONN: Connection | None = None
_context: Any = None


def in_sandbox() -> bool:
    """True inside a sandbox child (where loading structure code is allowed)."""
    return _IN_SANDBOX


def report_progress(payload: Any) -> None:
    """Send a progress message to the parent's callback; a no-op outside a sandbox child."""
    if _PROGRESS_CONN is not None:
        _PROGRESS_CONN.send(("progress", payload))


def _get_context() -> Any:
    """The forkserver context, with our preload set before the server first starts."""
    global _context
    if _context is None:
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(PRELOAD)
        _context = context
    return _context


def warm_up() -> float:
    """Start the fork server (if needed) and run one trivial child; returns the seconds taken."""
    start = time.perf_counter()
    run_sandboxed(_noop, limits=SandboxLimits(cpu_seconds=30, wall_seconds=60))
    return time.perf_counter() - start


def _noop() -> None:
    return None


def run_sandboxed(
    fn: Callable[..., Any],
    *args: Any,
    limits: SandboxLimits | None = None,
    progress: ProgressCallback | None = None,
) -> Any:
    """Run `fn(*args)` in a limited child and return its (picklable) result.

    Raises `SandboxTimeout`, `SandboxMemoryExceeded`, `SandboxCrashed` or `StructureFailed`; an
    error of this package raised in the child (e.g. `TrainingError`) is raised again here.
    """
    limits = limits or SandboxLimits()
    context = _get_context()
    receiver, sender = context.Pipe(duplex=False)
    process = context.Process(
        target=_child_main, args=(sender, limits, fn, args), name="interpret-sandbox", daemon=True
    )
    process.start()
    sender.close()
    try:
        return _collect(process, receiver, limits, progress)
    finally:
        receiver.close()
        if process.is_alive():
            process.kill()
        process.join(5)
        process.close()


def _collect(
    process: Any, receiver: Connection, limits: SandboxLimits, progress: ProgressCallback | None
) -> Any:
    deadline = time.monotonic() + limits.wall_seconds
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            process.kill()
            raise SandboxTimeout(
                f"The structure's code ran longer than {limits.wall_seconds:g} s and was "
                "stopped; look for a loop that never ends, or raise the time limit."
            )
        try:
            ready = receiver.poll(min(remaining, 0.5))
        except (EOFError, OSError):
            ready = True
        if not ready:
            if not process.is_alive():
                _raise_for_exit(process, limits)
            continue
        try:
            message = receiver.recv()
        except (EOFError, OSError):
            process.join(5)
            _raise_for_exit(process, limits)
        kind = message[0]
        if kind == "progress":
            if progress is not None:
                progress(message[1])
        elif kind == "result":
            return message[1]
        elif kind == "error":
            raise _error_from_child(message[1], limits)


def _raise_for_exit(process: Any, limits: SandboxLimits) -> None:
    process.join(5)
    code = process.exitcode
    if code in (-signal.SIGXCPU, -signal.SIGKILL) and code is not None:
        raise SandboxTimeout(
            f"The structure's code used more than {limits.cpu_seconds:g} s of CPU time and was "
            "stopped; look for a loop that never ends, or raise the CPU limit."
        )
    if code is not None and code < 0:
        name = signal.Signals(-code).name
        raise SandboxCrashed(f"The sandboxed process was killed by {name} before it finished.")
    raise SandboxCrashed(
        f"The sandboxed process stopped with exit code {code} before it returned a result "
        "(the code may have called exit())."
    )


def _error_from_child(info: dict[str, Any], limits: SandboxLimits) -> SandboxError | PolicyError:
    kind = info["kind"]
    message = info["message"]
    if kind == "memory":
        return SandboxMemoryExceeded(
            f"The structure's code asked for more memory than its {limits.memory_mb} MB limit "
            f"({message}); build smaller tensors."
        )
    if kind == "policy":
        error_class = _policy_error_class(info["class"])
        return error_class(message)
    if kind == "structure":
        return StructureFailed(message)
    if kind == "crash":
        return SandboxCrashed(f"The sandboxed process stopped early: {message}.")
    return SandboxError(f"The sandboxed task failed: {message}")


def _policy_error_class(name: str) -> type[PolicyError]:
    from interpretrt.policy import errors

    found = getattr(errors, name, None)
    if isinstance(found, type) and issubclass(found, PolicyError):
        return found
    return SandboxError


# --- the child side ------------------------------------------------------------------------


def _child_main(conn: Connection, limits: SandboxLimits, fn: Callable[..., Any],
                args: tuple[Any, ...]) -> None:
    global _IN_SANDBOX, _PROGRESS_CONN
    try:
        # A no-op when the fork server preloaded it; if someone else started the server without
        # our preload, this imports what the work needs before new files are blocked.
        import interpretrt.policy.warmup  # noqa: F401

        _silence_stdio()
        _apply_limits(limits, keep_fd=conn.fileno())
        _IN_SANDBOX = True
        _PROGRESS_CONN = conn
        result = fn(*args)
        conn.send(("result", result))
    except BaseException as exc:  # noqa: BLE001 - everything must reach the parent as a message
        _send_error(conn, exc)
    finally:
        # Skip interpreter shutdown and atexit handlers: the parent has what it needs.
        os._exit(0)


def _silence_stdio() -> None:
    devnull = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1, 2):
        os.dup2(devnull, fd)
    os.close(devnull)


def _address_space_bytes() -> int:
    with open("/proc/self/statm") as statm:
        pages = int(statm.read().split()[0])
    return pages * os.sysconf("SC_PAGE_SIZE")


def _apply_limits(limits: SandboxLimits, keep_fd: int) -> None:
    import torch

    torch.set_num_threads(1)
    # A write past RLIMIT_FSIZE then fails with an error instead of killing the child unseen.
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    cpu = max(1, int(limits.cpu_seconds + 0.999))
    used = resource.getrusage(resource.RUSAGE_SELF)
    already = int(used.ru_utime + used.ru_stime)
    resource.setrlimit(resource.RLIMIT_CPU, (cpu + already, cpu + already + 1))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    resource.setrlimit(resource.RLIMIT_FSIZE, (0, 0))
    baseline = _address_space_bytes()
    memory = baseline + limits.memory_mb * MIB
    resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
    if limits.block_new_files:
        _block_new_files()
    if limits.syscall_filter:
        seccomp.install()


def _block_new_files() -> None:
    """Set RLIMIT_NOFILE to the highest open fd + 1 and fill the holes below it.

    Every fd is then made inheritable, so that even a program started with exec (if code ever
    reached one) finds no free descriptor and cannot load its shared libraries.
    """
    open_fds = [int(name) for name in os.listdir("/proc/self/fd")]
    highest = max(open_fds)
    resource.setrlimit(resource.RLIMIT_NOFILE, (highest + 1, highest + 1))
    fillers = []
    while True:
        try:
            fillers.append(os.open(os.devnull, os.O_RDONLY))
        except OSError:
            break
    for fd in (*open_fds, *fillers):
        with contextlib.suppress(OSError):
            os.set_inheritable(fd, True)


def _send_error(conn: Connection, exc: BaseException) -> None:
    info = _describe(exc)
    # A broken pipe means the parent is gone or has killed us: nothing left to tell.
    with contextlib.suppress(Exception):
        conn.send(("error", info))


def _structure_line(exc: BaseException) -> int | None:
    line = None
    for frame in traceback.extract_tb(exc.__traceback__):
        if frame.filename == STRUCTURE_FILENAME:
            line = frame.lineno
    return line


def _describe(exc: BaseException) -> dict[str, Any]:
    text = f"{type(exc).__name__}: {exc}"
    if isinstance(exc, MemoryError) or "can't allocate memory" in str(exc) or (
        "not enough memory" in str(exc)
    ):
        return {"kind": "memory", "message": text[:300]}
    if isinstance(exc, PolicyError):
        return {"kind": "policy", "class": type(exc).__name__, "message": str(exc)}
    line = _structure_line(exc)
    if isinstance(exc, RecursionError):
        where = f" on line {line}" if line else ""
        return {"kind": "structure",
                "message": f"The structure's code recursed without end{where}; remove the "
                           "recursion."}
    if line is not None:
        return {"kind": "structure",
                "message": f"The structure's code failed on line {line}: {text[:400]}"}
    if isinstance(exc, SystemExit):
        return {"kind": "crash", "message": f"the code tried to exit ({exc.code})"}
    return {"kind": "task", "message": text[:600]}
