"""Top-level functions the sandbox tests run in a child (they must be importable by name)."""

from __future__ import annotations

import contextlib
import os
import time
from typing import Any

from interpretrt.policy.sandbox import in_sandbox, report_progress


def add(a: int, b: int) -> int:
    return a + b


def where_am_i() -> dict[str, Any]:
    import torch

    return {"pid": os.getpid(), "in_sandbox": in_sandbox(), "threads": torch.get_num_threads()}


def fork_origin() -> dict[str, Any]:
    """Who forked this child, and whether torch was imported before this function ran."""
    import sys

    return {"parent": os.getppid(), "torch_loaded": "torch" in sys.modules}


def count_with_progress(n: int) -> int:
    for i in range(n):
        report_progress(i)
    return n


def spin_forever() -> None:
    while True:
        pass


def sleep_forever() -> None:
    time.sleep(3600)


def report_pid_then_sleep() -> None:
    """Tell the parent this child's pid (as progress), then never finish."""
    report_progress(os.getpid())
    time.sleep(3600)


def hard_exit(code: int) -> None:
    os._exit(code)


def allocate_mb(mb: int) -> int:
    return len(bytearray(mb * 1024 * 1024))


def write_file(path: str) -> None:
    with open(path, "w") as handle:
        handle.write("escaped")


def raise_value_error() -> None:
    raise ValueError("plain failure")


def raise_training_error() -> None:
    from interpretrt.policy.errors import reportable

    raise reportable("training.diverged", batch=7)


def try_forbidden_actions(parent_pid: int, victim: str) -> dict[str, str]:
    """Attempt what the syscall filter forbids; report how each attempt ended."""
    import threading

    outcomes: dict[str, str] = {}

    def attempt(name: str, action: Any) -> None:
        try:
            action()
            outcomes[name] = "done"
        except OSError as exc:
            outcomes[name] = type(exc).__name__

    attempt("kill_parent", lambda: os.kill(parent_pid, 0))
    attempt("fork", os.fork)
    attempt("unlink", lambda: os.unlink(victim))
    attempt("rename", lambda: os.rename(victim, victim + ".moved"))
    attempt("chmod", lambda: os.chmod(victim, 0o777))
    attempt("socket", lambda: __import__("socket").socket())
    box: list[int] = []
    thread = threading.Thread(target=lambda: box.append(1))
    thread.start()
    thread.join()
    outcomes["thread"] = "done" if box == [1] else "failed"
    return outcomes


def call_structure(code: str, tiles: Any, indicators: Any) -> dict[str, Any]:
    """Load code in the child; the call mode, its batched output and a per-sample loop's."""
    import torch

    from interpretrt.policy.runtime import PolicyModel, load_structure

    core = load_structure(code)
    model = PolicyModel(core)
    t, i = torch.as_tensor(tiles), torch.as_tensor(indicators)
    with torch.no_grad():
        batched = model(t, i).numpy()
        if model.mode == "batched":
            single = [core(t[k : k + 1], i[k : k + 1])[0].numpy() for k in range(len(t))]
        else:
            single = [core(t[k], i[k]).numpy() for k in range(len(t))]
    return {"mode": model.mode, "batched": batched, "single": single}


def act_with_artifact(artifact: bytes, tiles: Any, indicators: Any) -> Any:
    from interpretrt.policy.loading import load_batch_policy

    return load_batch_policy(artifact)(tiles, indicators)


def load_structure_here(code: str) -> None:
    from interpretrt.policy.runtime import load_structure

    load_structure(code)


def fit_both_ways(code: str | None, arrays: tuple, n_batches: int = 40,
                  kind: str = "structured", options: dict[str, Any] | None = None
                  ) -> dict[str, Any]:
    """Fit the same model with the compiled step and with eager autograd; what each gave
    (`options`: more `BCConfig` fields, e.g. the prior anchor)."""
    from interpretrt.policy.training import BCConfig, build_model, fit, named_params

    out: dict[str, Any] = {}
    for compiled in (True, False):
        config = BCConfig(n_batches=n_batches, batch_size=64, compiled_step=compiled,
                          **(options or {}))
        model, _, _ = build_model(kind, config, code)
        outcome = fit(model, arrays, config)
        out["compiled" if compiled else "eager"] = {
            "curve": outcome.curve, "params": named_params(model),
            "step_mode": outcome.step_mode, "step_note": outcome.step_note,
            "best_batch": outcome.best_batch, "validation": outcome.validation,
        }
    return out


# --- what code with full Python in the child would try (these run only in sandbox children) ---


def result_pipe_fd() -> int:
    from interpretrt.policy import sandbox

    assert sandbox._PROGRESS_CONN is not None
    return sandbox._PROGRESS_CONN.fileno()


class _Marker:
    """A pickle whose loading would create `path`: what a child could send to a parent that
    unpickles."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        return (os.system, (f"touch {self.path}",))


def send_pickle(marker: str) -> None:
    """Write a crafted pickle frame straight to the result pipe, as multiprocessing frames it."""
    import pickle
    import struct

    payload = pickle.dumps(("result", _Marker(marker)))
    os.write(result_pipe_fd(), struct.pack("!i", len(payload)) + payload)
    time.sleep(5)


def send_garbage(kind: str) -> None:
    """Malformed wire messages: bad magic, a huge declared header, deep nesting, a bad blob."""
    import struct

    from interpretrt.policy import wire

    bodies = {
        "magic": b"XXXX" + b"\0" * 40,
        "header": struct.pack("<4sI", wire.MAGIC, 2**31) + b"{}",
        "nesting": wire._HEADER.pack(wire.MAGIC, 200_003) + b"[" * 100_000 + b"]" * 100_000
        + b"   ",
        "blob": wire._HEADER.pack(wire.MAGIC, 80) + (
            b'{"type":"result","body":{"$blob":0},"blobs":[{"kind":"array","dtype":"object",'
            b'"shape":[9]}]}').ljust(80),
    }
    data = bodies[kind]
    os.write(result_pipe_fd(), struct.pack("!i", len(data)) + data)
    time.sleep(3600)  # only the parent's reading of the garbage can end this before the limit


def send_oversized() -> None:
    import struct

    os.write(result_pipe_fd(), struct.pack("!i", 2**30))
    time.sleep(5)


def raise_with_secret(secret: str) -> None:
    raise ValueError(f"the secret is {secret}")


def where_am_i_really() -> dict[str, Any]:
    """Who and where the child is, once confined."""
    outcome: dict[str, Any] = {"uid": os.getuid(), "gid": os.getgid(), "cwd": os.getcwd()}
    for name, action in (("listdir_root", lambda: os.listdir("/")),
                         ("read_passwd", lambda: open("/etc/passwd").read()),  # noqa: SIM115
                         ("stat_passwd", lambda: os.stat("/etc/passwd"))):
        try:
            action()
            outcome[name] = "done"
        except OSError as exc:
            outcome[name] = type(exc).__name__
    outcome["fds"] = sorted(_open_fds())
    return outcome


def _open_fds() -> list[int]:
    import fcntl

    found = []
    for fd in range(256):
        try:
            fcntl.fcntl(fd, fcntl.F_GETFD)
            found.append(fd)
        except OSError:
            continue
    return found


def close_everything_then_open(path: str) -> dict[str, str]:
    """Close every descriptor but the result pipe, then try to open, create and truncate."""
    import ctypes

    keep = result_pipe_fd()
    for fd in range(1024):
        if fd != keep:
            with contextlib.suppress(OSError):
                os.close(fd)
    outcomes: dict[str, str] = {}
    libc = ctypes.CDLL(None, use_errno=True)
    attempts = {
        "read_passwd": lambda: os.open("/etc/passwd", os.O_RDONLY),
        "create": lambda: os.open(path, os.O_CREAT | os.O_WRONLY, 0o644),
        "truncate": lambda: os.truncate(path, 0),
        "raw_openat": lambda: _raw(libc, 257, -100, path.encode(), os.O_CREAT | os.O_WRONLY),
        "mmap_pipe": lambda: __import__("mmap").mmap(keep, 4096),
        "socket": lambda: __import__("socket").socket(),
        "unix_socket": lambda: __import__("socket").socket(__import__("socket").AF_UNIX),
        "setuid_root": lambda: os.setuid(0),
        # Even lowering a limit, which the kernel always allows, is refused: no prlimit at all.
        "change_limit": lambda: __import__("resource").setrlimit(
            __import__("resource").RLIMIT_NOFILE, (1, 1)),
    }
    for name, action in attempts.items():
        try:
            action()
            outcomes[name] = "done"
        except (OSError, ValueError) as exc:
            outcomes[name] = type(exc).__name__
    return outcomes


def _raw(libc: Any, number: int, *args: Any) -> None:
    import ctypes

    if libc.syscall(number, *args) < 0:
        raise OSError(ctypes.get_errno(), "refused")


def kill_myself_in(seconds: float) -> None:
    """Stand-in for the OOM killer: SIGKILL after a moment (signals to itself stay allowed)."""
    import signal
    import threading

    time.sleep(seconds)
    signal.pthread_kill(threading.get_ident(), signal.SIGKILL)


def scribble_on_inherited_fds() -> int:
    """Write to every descriptor but the result pipe: the fork server's alive pipe and the
    resource tracker's pipe, if the child still held them, would take this (the first makes the
    fork server exit, the second registers names it would later unlink)."""
    keep, written = result_pipe_fd(), 0
    for fd in range(3, 256):
        if fd == keep:
            continue
        try:
            os.write(fd, b"REGISTER:/interpret-victim:shared_memory\n")
            written += 1
        except OSError:
            continue
    return written


def environment_names() -> list[str]:
    return sorted(os.environ)
