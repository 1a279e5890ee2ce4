"""Top-level functions the sandbox tests run in a child (they must be importable by name)."""

from __future__ import annotations

import os
import time
from typing import Any

from interpretrt.policy.sandbox import in_sandbox, report_progress


def add(a: int, b: int) -> int:
    return a + b


def where_am_i() -> dict[str, Any]:
    import torch

    return {"pid": os.getpid(), "in_sandbox": in_sandbox(), "threads": torch.get_num_threads()}


def count_with_progress(n: int) -> int:
    for i in range(n):
        report_progress(i)
    return n


def spin_forever() -> None:
    while True:
        pass


def sleep_forever() -> None:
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
    from interpretrt.policy.errors import TrainingError

    raise TrainingError("no demonstrations")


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
    from interpretrt.policy.runtime import load_batch_policy

    return load_batch_policy(artifact)(tiles, indicators)


def load_structure_here(code: str) -> None:
    from interpretrt.policy.runtime import load_structure

    load_structure(code)


def fit_both_ways(code: str | None, arrays: tuple, n_batches: int = 40,
                  kind: str = "structured") -> dict[str, Any]:
    """Fit the same model with the compiled step and with eager autograd; what each gave."""
    from interpretrt.policy.training import BCConfig, build_model, fit, named_params

    out: dict[str, Any] = {}
    for compiled in (True, False):
        config = BCConfig(n_batches=n_batches, batch_size=64, compiled_step=compiled)
        model, _, _ = build_model(kind, config, code)
        outcome = fit(model, arrays, config)
        out["compiled" if compiled else "eager"] = {
            "curve": outcome.curve, "params": named_params(model),
            "step_mode": outcome.step_mode, "step_note": outcome.step_note,
        }
    return out
