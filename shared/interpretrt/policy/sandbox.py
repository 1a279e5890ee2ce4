"""Run work that touches untrusted structure code in a child process that holds no privilege.

`run_sandboxed(fn, *args, result=SCHEMA, limits=..., progress=...)` runs a top-level function in
a fresh child started from a warm fork server (torch, numpy and the environment already imported,
torch's lazy paths already taken), so a call costs tens of milliseconds rather than a torch
import. Whole jobs move into the child (a training loop, a rollout), never one call per step.

Before it calls `fn`, the child, in this order:

* points stdin/stdout/stderr at /dev/null;
* closes every other descriptor, enters new mount/network/IPC/UTS namespaces with an empty,
  read-only root, and drops to an unprivileged user (`isolation`; each where it has the rights);
* caps CPU time, address space (above its baseline after the torch import, since torch alone maps
  gigabytes it never touches), file size (0), core dumps (0) and descriptors; runs torch on one
  thread;
* installs the default-deny system-call filter (`seccomp`): no file, socket, process, signal to
  others, or change of user, limits or root, whatever the code does inside Python.

The child answers in the wire format (`wire`): one `result`, or one `error` made of a kind, a
built-in exception's name, a line number and, for our own errors, a code with typed parameters;
and `progress` messages (numbers) while it works. The parent reads raw bytes (never `recv()`,
which would unpickle), decodes them with bounds on every size, checks the result against the
caller's `result` schema, writes every sentence a person reads from its own templates, and kills
the child at the wall-clock limit or at the first malformed message. docs/policy.md says what
each layer stops.

This module does not load structure code itself: `runtime.load_structure` does, and refuses to
unless it runs inside a sandbox child.
"""

from __future__ import annotations

import builtins
import contextlib
import functools
import logging
import multiprocessing
import os
import resource
import signal
import subprocess
import threading
import time
import traceback
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Any

from pydantic_settings import BaseSettings, SettingsConfigDict

from interpretrt.policy import isolation, seccomp, wire
from interpretrt.policy.errors import (
    PolicyError,
    SandboxCrashed,
    SandboxError,
    SandboxMemoryExceeded,
    SandboxProtocolError,
    SandboxTimeout,
    StructureFailed,
    from_child,
)

log = logging.getLogger(__name__)

STRUCTURE_FILENAME = "<structure>"
# Imported once by the fork server. `warmup` imports the environment and the rollout code inside
# a try: an import that raises anything but ImportError here would stop the fork server.
PRELOAD = ["__main__", "interpretrt.policy.warmup"]
MIB = 1024 * 1024
# Built-in exceptions a child may name; any other class is reported as "an error".
REPORTABLE_CLASSES = frozenset(
    name for name, value in vars(builtins).items()
    if isinstance(value, type) and issubclass(value, BaseException)
)
_CLOCK_TICKS = os.sysconf("SC_CLK_TCK")

ProgressCallback = Callable[[Any], None]
# A progress message is a number or a short list of numbers (training sends batch and loss).
ProgressPayload = int | float | list[int | float]


class SandboxLimits(BaseSettings):
    """Limits of one sandboxed call; env vars `INTERPRET_SANDBOX_CPU_SECONDS` and so on."""

    model_config = SettingsConfigDict(env_prefix="INTERPRET_SANDBOX_", extra="ignore",
                                      hide_input_in_errors=True)

    cpu_seconds: float = 60.0
    """CPU time the child may use (RLIMIT_CPU, rounded up to whole seconds)."""
    wall_seconds: float = 120.0
    """Wall-clock time before the parent kills the child."""
    memory_mb: int = 1024
    """Address space the child may add above its baseline after torch is imported."""
    result_mb: int = 64
    """The largest message the parent reads from a child; a longer one stops the child."""
    uid: int = 65534
    """The unprivileged user a child runs as when the worker is root (65534: nobody)."""
    gid: int = 65534
    """Its group."""
    isolation: bool = True
    """Close descriptors, enter namespaces with an empty root, drop the user (`isolation`)."""
    require_isolation: bool = False
    """Refuse to run when namespaces or the empty root cannot be had (a bare host where they
    should work); off by default, since a default container refuses them and the system-call
    filter still forbids every file and socket there."""
    block_new_files: bool = True
    """Cap RLIMIT_NOFILE at the descriptors the child holds once the work starts."""
    syscall_filter: bool = True
    """Install the default-deny system-call filter (`seccomp`). Where the platform has none, a
    child refuses to run unless this is False (an operator's explicit choice)."""


_IN_SANDBOX = False
_PROGRESS_CONN: Connection | None = None
_context: Any = None


def in_sandbox() -> bool:
    """True inside a sandbox child (where loading structure code is allowed)."""
    return _IN_SANDBOX


def report_progress(payload: Any) -> None:
    """Send a progress message (a number or a few) to the parent; a no-op outside a child."""
    if _PROGRESS_CONN is not None:
        _PROGRESS_CONN.send_bytes(wire.encode("progress", payload))


def _get_context() -> Any:
    """The forkserver context, with our preload set and the server running on a clean
    environment (see `_ensure_fork_server`)."""
    global _context
    if _context is None:
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload(PRELOAD)
        _context = context
    _ensure_fork_server()
    return _context


# What the fork server (and so every child) keeps of the worker's environment: what Python,
# torch and numpy read. Secrets (the store token, the LLM key, database URLs) are not on it: a
# child that got past Python could read its own memory and hide them in the numbers it returns.
CHILD_ENVIRONMENT = frozenset({
    "PATH", "LANG", "LANGUAGE", "LC_ALL", "LC_CTYPE", "LC_NUMERIC", "TZ", "TMPDIR", "HOME",
    "PYTHONPATH", "PYTHONHASHSEED", "PYTHONDONTWRITEBYTECODE", "PYTHONUNBUFFERED", "VIRTUAL_ENV",
    "OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "OPENBLAS_CORETYPE",
    "OPENBLAS_L2_SIZE",
})
_START_LOCK = threading.Lock()


def _ensure_fork_server() -> None:
    """Start the fork server, if it is not running, with only `CHILD_ENVIRONMENT`.

    multiprocessing starts it through `util.spawnv_passfds`, which passes this process's whole
    environment. For the moment of the start that function is replaced by one that passes the
    narrow environment; `os.environ` itself is never touched, since other threads of the worker
    (a threads-pool worker's other jobs) read their settings from it at any moment.
    """
    from multiprocessing import forkserver, util

    with _START_LOCK:
        if _fork_server_alive(forkserver._forkserver):
            return
        narrow = {name: value for name, value in os.environ.items()
                  if name in CHILD_ENVIRONMENT}
        spawn = util.spawnv_passfds
        util.spawnv_passfds = functools.partial(_spawn_with_environment, narrow)
        try:
            forkserver.ensure_running()
        finally:
            util.spawnv_passfds = spawn


#: The processes started so (the fork server and multiprocessing's resource tracker), kept: a
#: dropped `Popen` would be reaped by `subprocess` behind multiprocessing's back, which waits for
#: them itself. One pair per start of the fork server.
_spawned: list[subprocess.Popen[bytes]] = []


def _spawn_with_environment(env: dict[str, str], path: str, args: list[str],
                            passfds: Any) -> int:
    """`multiprocessing.util.spawnv_passfds` with an environment of its own."""
    process = subprocess.Popen(args, executable=path, env=env, close_fds=True,
                               pass_fds=tuple(sorted(map(int, passfds))), restore_signals=False)
    _spawned.append(process)
    return process.pid


def _fork_server_alive(server: Any) -> bool:
    pid = getattr(server, "_forkserver_pid", None)
    if pid is None:
        return False
    try:
        with open(f"/proc/{pid}/stat", "rb") as stat:
            return stat.read().rsplit(b")", 1)[1].split()[0] != b"Z"
    except OSError:
        return False


def warm_up() -> float:
    """Start the fork server (if needed) and run one trivial child; returns the seconds taken."""
    start = time.perf_counter()
    run_sandboxed(_noop, result=None, limits=SandboxLimits(cpu_seconds=30, wall_seconds=60))
    return time.perf_counter() - start


def _noop() -> None:
    return None


def run_sandboxed(
    fn: Callable[..., Any],
    *args: Any,
    result: Any,
    limits: SandboxLimits | None = None,
    progress: ProgressCallback | None = None,
) -> Any:
    """Run `fn(*args)` in a limited child and return its result, checked against `result`.

    `result` is the schema (any type pydantic accepts, checked strictly: a model, `int`,
    `dict[str, float]`, `wire.array("float32", (None, 3))`, ...). Raises `SandboxTimeout`,
    `SandboxMemoryExceeded`, `SandboxCrashed`, `SandboxProtocolError` or `StructureFailed`; an
    error of this package that the child reported by code (e.g. `TrainingError`) is rebuilt here.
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
        body = _collect(process, receiver, limits, progress)
        try:
            return wire.parse(result, body)
        except wire.WireError as error:
            raise SandboxProtocolError(_protocol_message(error)) from None
    finally:
        receiver.close()
        _reap(process)


def _protocol_message(error: wire.WireError) -> str:
    return (f"The sandboxed process sent back something that is not a valid answer ({error}) "
            "and was stopped.")


class _Watch:
    """The child's CPU time as last seen, to tell a CPU-limit kill from a kill from outside."""

    def __init__(self, pid: int | None) -> None:
        self.pid = pid
        self.cpu_seconds = 0.0

    def sample(self) -> None:
        with contextlib.suppress(OSError, ValueError, IndexError):
            with open(f"/proc/{self.pid}/stat", "rb") as stat:
                fields = stat.read().rsplit(b")", 1)[1].split()
            self.cpu_seconds = (int(fields[11]) + int(fields[12])) / _CLOCK_TICKS


def _reap(process: Any) -> None:
    """Kill and wait for a child; on a loaded machine a killed child can take longer than one
    join to go, and `close()` refuses a process that still runs: never let cleanup raise."""
    for _ in range(12):
        if process.is_alive():
            process.kill()
        process.join(5)
        if not process.is_alive():
            process.close()
            return
    log.warning("sandbox child %s did not exit after SIGKILL; leaving it to the reaper",
                process.pid)


def _collect(
    process: Any, receiver: Connection, limits: SandboxLimits, progress: ProgressCallback | None
) -> Any:
    deadline = time.monotonic() + limits.wall_seconds
    watch = _Watch(process.pid)
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            process.kill()
            raise SandboxTimeout(
                f"The structure's code ran longer than {limits.wall_seconds:g} s and was "
                "stopped; look for a loop that never ends, or raise the time limit."
            )
        watch.sample()
        try:
            ready = receiver.poll(min(remaining, 0.5))
        except (EOFError, OSError):
            ready = True
        if not ready:
            if process.is_alive():
                continue
            # The child may have sent its result and exited between the poll and this check:
            # look at the pipe once more before calling its exit a failure.
            try:
                ready = receiver.poll(0)
            except (EOFError, OSError):
                ready = True
            if not ready:
                _raise_for_exit(process, limits, watch)
        kind, body = _receive(process, receiver, limits, watch)
        if kind == "progress":
            if progress is not None:
                progress(_checked_progress(process, body))
        elif kind == "result":
            return body
        else:
            raise _error_from_child(body, limits)


def _receive(process: Any, receiver: Connection, limits: SandboxLimits,
             watch: _Watch) -> tuple[str, Any]:
    try:
        raw = receiver.recv_bytes(maxlength=limits.result_mb * MIB)
    except EOFError:
        process.join(5)
        _raise_for_exit(process, limits, watch)
    except OSError:
        process.kill()
        raise SandboxProtocolError(
            f"The sandboxed process sent a message longer than {limits.result_mb} MB and was "
            "stopped.") from None
    try:
        return wire.decode(raw)
    except wire.WireError as error:
        process.kill()
        raise SandboxProtocolError(_protocol_message(error)) from None


def _checked_progress(process: Any, body: Any) -> Any:
    try:
        value = wire.parse(ProgressPayload, body)
    except wire.WireError as error:
        process.kill()
        raise SandboxProtocolError(_protocol_message(error)) from None
    if isinstance(value, list) and len(value) > 8:
        process.kill()
        raise SandboxProtocolError("The sandboxed process sent an oversized progress message "
                                   "and was stopped.")
    return value


def _raise_for_exit(process: Any, limits: SandboxLimits, watch: _Watch) -> None:
    process.join(5)
    code = process.exitcode
    # The kernel sends SIGXCPU at the soft CPU limit and SIGKILL one second later (a child that
    # ignores SIGXCPU); any other SIGKILL came from outside (the OOM killer, a container limit).
    cpu_limited = code == -signal.SIGXCPU or (
        code == -signal.SIGKILL and watch.cpu_seconds >= limits.cpu_seconds - 1.5)
    if cpu_limited:
        raise SandboxTimeout(
            f"The structure's code used more than {limits.cpu_seconds:g} s of CPU time and was "
            "stopped; look for a loop that never ends, or raise the CPU limit."
        )
    if code is not None and code < 0:
        name = signal.Signals(-code).name
        raise SandboxCrashed(f"The sandboxed process was killed by {name} before it finished "
                             "(from outside, e.g. by the out-of-memory killer).")
    raise SandboxCrashed(
        f"The sandboxed process stopped with exit code {code} before it returned a result "
        "(the code may have called exit())."
    )


def _error_from_child(info: Any, limits: SandboxLimits) -> SandboxError | PolicyError:
    """The parent's own sentence for what a child reported (see `_describe` for the fields)."""
    if not isinstance(info, dict):
        return SandboxProtocolError("The sandboxed process reported an error in a form that is "
                                    "not valid and was stopped.")
    kind = info.get("kind")
    named = info.get("class")
    error_class = named if isinstance(named, str) and named in REPORTABLE_CLASSES else None
    line = info.get("line")
    line = line if isinstance(line, int) and not isinstance(line, bool) and 0 < line < 10**6 \
        else None
    if kind == "memory":
        return SandboxMemoryExceeded(
            f"The structure's code asked for more memory than its {limits.memory_mb} MB limit; "
            "build smaller tensors.")
    if kind == "reported":
        rebuilt = from_child(info.get("code"), info.get("params"))
        if rebuilt is not None:
            return rebuilt
    if kind == "exit":
        return SandboxCrashed("The sandboxed process stopped early: the code tried to exit.")
    if kind == "unavailable":
        return SandboxError(
            "The sandbox could not put its isolation in place on this machine (a system-call "
            "filter, or namespaces where INTERPRET_SANDBOX_REQUIRE_ISOLATION is set), so nothing "
            "ran; docs/policy.md says what each layer needs.")
    if kind in ("structure", "recursion") and line is not None:
        return _structure_failed(kind, error_class, line)
    return SandboxError(f"The sandboxed task failed with {_a(error_class)}.")


def _a(error_class: str | None) -> str:
    if error_class is None:
        return "an error"
    return f"an {error_class}" if error_class[0] in "AEIOU" else f"a {error_class}"


def _structure_failed(kind: str, error_class: str | None, line: int) -> StructureFailed:
    if kind == "recursion":
        error = StructureFailed(f"The structure's code recursed without end on line {line}; "
                                "remove the recursion.")
    else:
        error = StructureFailed(f"The structure's code failed on line {line} with "
                                f"{_a(error_class)}.")
    error.line, error.error_class = line, error_class or ("RecursionError" if kind ==
                                                          "recursion" else None)
    return error


# --- the child side ------------------------------------------------------------------------


def _child_main(conn: Connection, limits: SandboxLimits, fn: Callable[..., Any],
                args: tuple[Any, ...]) -> None:
    global _IN_SANDBOX, _PROGRESS_CONN
    try:
        # A no-op when the fork server preloaded it; if someone else started the server without
        # our preload, this imports what the work needs before the file system goes away. Lazy
        # because importing warmup runs a training step: only a child may (the one import
        # tests/test_import_rules.py sets aside in its cycle check).
        import interpretrt.policy.warmup  # noqa: F401

        _silence_stdio()
        _confine(limits, keep_fd=conn.fileno())
        _IN_SANDBOX = True
        _PROGRESS_CONN = conn
        answer = wire.encode("result", fn(*args))
    except BaseException as exc:  # noqa: BLE001 - everything must reach the parent as a message
        answer = _error_message(exc)
    # A broken pipe means the parent is gone or has killed us: nothing left to tell.
    with contextlib.suppress(Exception):
        conn.send_bytes(answer)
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


def _confine(limits: SandboxLimits, keep_fd: int) -> None:
    """Everything between the fork and the task: isolation, limits, then the filter, last."""
    import torch

    torch.set_num_threads(1)
    if limits.syscall_filter and not seccomp.supported():
        raise SandboxUnavailable("no system-call filter on this platform")
    baseline = _address_space_bytes()
    if limits.isolation:
        got = isolation.isolate({0, 1, 2, keep_fd}, limits.uid, limits.gid)
        if limits.require_isolation and got.missing:
            raise SandboxUnavailable("missing: " + ", ".join(got.missing))
    # A write past RLIMIT_FSIZE then fails with an error instead of killing the child unseen.
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    cpu = max(1, int(limits.cpu_seconds + 0.999))
    used = resource.getrusage(resource.RUSAGE_SELF)
    already = int(used.ru_utime + used.ru_stime)
    resource.setrlimit(resource.RLIMIT_CPU, (cpu + already, cpu + already + 1))
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    resource.setrlimit(resource.RLIMIT_FSIZE, (0, 0))
    memory = baseline + limits.memory_mb * MIB
    resource.setrlimit(resource.RLIMIT_AS, (memory, memory))
    if limits.block_new_files:
        highest = max(0, 1, 2, keep_fd) + 1
        resource.setrlimit(resource.RLIMIT_NOFILE, (highest, highest))
    if limits.syscall_filter:
        seccomp.install()


class SandboxUnavailable(Exception):
    """The child could not put a required layer in place; it runs nothing."""


def _structure_line(exc: BaseException) -> int | None:
    """The last line of the structure's code in the traceback (no source lookup: no files)."""
    line = None
    with contextlib.suppress(Exception):
        for frame, lineno in traceback.walk_tb(exc.__traceback__):
            if frame.f_code.co_filename == STRUCTURE_FILENAME:
                line = lineno
    return line


def _is_memory_error(exc: BaseException) -> bool:
    if isinstance(exc, MemoryError):
        return True
    # torch reports a failed CPU allocation as a RuntimeError; its text never leaves the child.
    try:
        text = str(exc) if isinstance(exc, RuntimeError) else ""
    except Exception:  # noqa: BLE001 - a hostile __str__
        return False
    return "can't allocate memory" in text or "not enough memory" in text


def _describe(exc: BaseException) -> dict[str, Any]:
    """What a child says of an exception: a kind, a class name, a line, a code; never its text.

    The text of an exception never leaves the child: structure code can put anything in it.
    """
    error_class = type(exc).__name__ if type(exc).__name__ in REPORTABLE_CLASSES else None
    if _is_memory_error(exc):
        return {"kind": "memory"}
    if isinstance(exc, PolicyError) and exc.code is not None:
        return {"kind": "reported", "code": exc.code, "params": exc.params}
    if isinstance(exc, SandboxUnavailable):
        return {"kind": "unavailable"}
    if isinstance(exc, SystemExit):
        return {"kind": "exit"}
    kind = "recursion" if isinstance(exc, RecursionError) else "structure"
    line = _structure_line(exc)
    return {"kind": kind if line is not None else "task", "class": error_class, "line": line}


def _error_message(exc: BaseException) -> bytes:
    try:
        return wire.encode("error", _describe(exc))
    except BaseException:  # noqa: BLE001 - a hostile exception must not keep us from answering
        return wire.encode("error", {"kind": "task"})
