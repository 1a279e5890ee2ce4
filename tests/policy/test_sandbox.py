"""The sandbox: limits hold, errors are readable, and the host is never harmed."""

from __future__ import annotations

import os
import resource
import time
from pathlib import Path

import pytest

from interpretrt.policy.checks import dry_run
from interpretrt.policy.errors import (
    SandboxCrashed,
    SandboxError,
    SandboxMemoryExceeded,
    SandboxTimeout,
    TrainingError,
)
from interpretrt.policy.sandbox import SandboxLimits, in_sandbox, run_sandboxed
from tests.policy import tasks

HEADER = "import torch\nfrom torch import nn\n\n"


def hostile(init: str = "pass", forward: str = "return torch.zeros(tiles.shape[0], 3)") -> str:
    """A RacecarPolicy with the given __init__ and forward bodies (one line each, or ; joined)."""
    return HEADER + (
        "class RacecarPolicy(nn.Module):\n"
        "    def __init__(self):\n"
        "        super().__init__()\n"
        f"        {init}\n\n"
        "    def forward(self, tiles, indicators):\n"
        f"        {forward}\n"
    )


# Reaches os.system / os._exit through object's subclasses: no import, no builtins needed.
OS_GLOBALS = ("[c for c in ().__class__.__base__.__subclasses__() "
              "if c.__name__ == '_wrap_close'][0].__init__.__globals__")


def test_runs_a_function_in_a_limited_child(warm_sandbox: float) -> None:
    assert run_sandboxed(tasks.add, 2, 3) == 5
    info = run_sandboxed(tasks.where_am_i)
    assert info["pid"] != os.getpid()
    assert info["in_sandbox"] is True and info["threads"] == 1
    assert not in_sandbox()


def test_progress_reaches_the_parent(warm_sandbox: float) -> None:
    seen: list[int] = []
    assert run_sandboxed(tasks.count_with_progress, 5, progress=seen.append) == 5
    assert seen == [0, 1, 2, 3, 4]


def test_a_warm_call_is_quick(warm_sandbox: float) -> None:
    run_sandboxed(tasks.add, 1, 1)
    start = time.perf_counter()
    run_sandboxed(tasks.add, 1, 1)
    # Generous on a shared machine; a cold torch import alone takes about 2 s.
    assert time.perf_counter() - start < 1.0


def test_cpu_limit(warm_sandbox: float) -> None:
    # A generous wall clock, so that on a busy machine the CPU limit is what fires.
    limits = SandboxLimits(cpu_seconds=1, wall_seconds=60)
    with pytest.raises(SandboxTimeout, match="CPU time"):
        run_sandboxed(tasks.spin_forever, limits=limits)


def test_wall_clock_limit(warm_sandbox: float) -> None:
    start = time.monotonic()
    with pytest.raises(SandboxTimeout, match="longer than 0.5 s"):
        run_sandboxed(tasks.sleep_forever, limits=SandboxLimits(wall_seconds=0.5))
    assert time.monotonic() - start < 3


def test_memory_limit(tight_limits: SandboxLimits) -> None:
    assert run_sandboxed(tasks.allocate_mb, 64, limits=tight_limits) == 64 * 1024 * 1024
    with pytest.raises(SandboxMemoryExceeded, match="256 MB"):
        run_sandboxed(tasks.allocate_mb, 1024, limits=tight_limits)


def test_no_file_can_be_created(tight_limits: SandboxLimits, tmp_path: Path) -> None:
    target = tmp_path / "escaped.txt"
    with pytest.raises(SandboxError):
        run_sandboxed(tasks.write_file, str(target), limits=tight_limits)
    assert not target.exists()


def test_exit_is_a_crash(tight_limits: SandboxLimits) -> None:
    with pytest.raises(SandboxCrashed, match="exit code 3"):
        run_sandboxed(tasks.hard_exit, 3, limits=tight_limits)


def test_errors_come_back_readable(warm_sandbox: float) -> None:
    with pytest.raises(SandboxError, match="ValueError: plain failure"):
        run_sandboxed(tasks.raise_value_error)
    with pytest.raises(TrainingError, match="no demonstrations"):
        run_sandboxed(tasks.raise_training_error)


def test_limits_come_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("INTERPRET_SANDBOX_CPU_SECONDS", "7")
    monkeypatch.setenv("INTERPRET_SANDBOX_MEMORY_MB", "256")
    limits = SandboxLimits()
    assert (limits.cpu_seconds, limits.memory_mb) == (7, 256)


# --- hostile structures, run WITHOUT validation so the sandbox itself is what stops them ------


def _contained(code: str, limits: SandboxLimits, expect: str) -> str:
    report = dry_run(code, limits=limits, validate=False)
    assert not report.ok
    assert report.error and expect in report.error, report.error
    return report.error


@pytest.mark.parametrize(("name", "code", "expect"), [
    ("import os", hostile(init="import os; os.system('true')"), "not allowed"),
    ("import subprocess", hostile(forward="import subprocess; return tiles"), "not allowed"),
    ("open", hostile(forward="open('/tmp/x', 'w'); return tiles"), "open"),
    ("exit()", hostile(forward="exit(); return tiles"), "exit"),
    ("eval", hostile(forward="return eval('tiles')"), "eval"),
    ("getattr game", hostile(forward="return getattr(tiles, 'numpy')()"), "getattr"),
    ("recursion", hostile(forward="return self.forward(tiles, indicators)"), "recursed"),
    ("huge tensor", hostile(init="self.big = torch.zeros(2 ** 36)"), "memory"),
    ("memory bomb", hostile(init="self.x = [torch.ones(2 ** 20) for _ in range(100000)]"),
     "memory"),
    ("list bomb", hostile(init="self.x = [0] * (10 ** 10)"), "memory"),
], ids=lambda value: value if isinstance(value, str) and len(value) < 20 else "")
def test_hostile_code_is_contained(name: str, code: str, expect: str,
                                   tight_limits: SandboxLimits) -> None:
    _contained(code, tight_limits, expect)


@pytest.mark.parametrize("where", ["init", "forward"])
def test_infinite_loops_are_stopped(where: str, tight_limits: SandboxLimits) -> None:
    code = hostile(**{where: "while True: pass"})
    _contained(code, tight_limits, "was stopped")  # by the CPU or, on a busy machine, wall limit


def test_subclasses_escape_cannot_write_files_or_run_programs(
    tight_limits: SandboxLimits, tmp_path: Path
) -> None:
    target = tmp_path / "pwned"
    code = hostile(forward=f"{OS_GLOBALS}['system']('touch {target}'); "
                           f"{OS_GLOBALS}['open']('{target}2', 65); return torch.zeros(1, 3)")
    report = dry_run(code, limits=tight_limits, validate=False)
    assert not report.ok
    assert not target.exists() and not Path(f"{target}2").exists()


def test_torch_save_cannot_create_a_file(tight_limits: SandboxLimits, tmp_path: Path) -> None:
    target = tmp_path / "weights.pt"
    code = hostile(forward=f"torch.save(tiles, '{target}'); return tiles")
    _contained(code, tight_limits, "line")
    assert not target.exists()


def test_exit_through_an_escape_is_a_crash(tight_limits: SandboxLimits) -> None:
    code = hostile(forward=f"{OS_GLOBALS}['_exit'](4); return tiles")
    _contained(code, tight_limits, "exit code 4")


def test_the_host_is_unharmed(tight_limits: SandboxLimits, tmp_path: Path) -> None:
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    for code in (hostile(init="self.x = [torch.ones(2 ** 20) for _ in range(100000)]"),
                 hostile(forward="while True: pass"),
                 hostile(forward=f"{OS_GLOBALS}['kill']({os.getpid()}, 9); return tiles")):
        dry_run(code, limits=tight_limits, validate=False)
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    assert after - before < 200 * 1024  # KiB: the bombs went off in the children
    assert run_sandboxed(tasks.add, 1, 2) == 3
    assert list(tmp_path.iterdir()) == []


def test_syscall_filter_refuses_actions_on_the_machine(tight_limits: SandboxLimits,
                                                       tmp_path: Path) -> None:
    victim = tmp_path / "keep-me"
    victim.write_text("precious")
    victim.chmod(0o600)
    outcomes = run_sandboxed(tasks.try_forbidden_actions, os.getpid(), str(victim),
                             limits=tight_limits)
    assert outcomes["thread"] == "done"
    for name in ("kill_parent", "fork", "unlink", "rename", "chmod", "socket"):
        assert outcomes[name] == "PermissionError", (name, outcomes)
    assert victim.read_text() == "precious" and victim.stat().st_mode & 0o777 == 0o600
