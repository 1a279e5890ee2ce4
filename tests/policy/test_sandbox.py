"""The sandbox: limits hold, errors are readable, and the host is never harmed."""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

from interpretrt.policy.checks import dry_run
from interpretrt.policy.errors import (
    SandboxCrashed,
    SandboxError,
    SandboxMemoryExceeded,
    SandboxProtocolError,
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
    assert run_sandboxed(tasks.add, 2, 3, result=int) == 5
    info = run_sandboxed(tasks.where_am_i, result=dict[str, int | bool])
    assert info["pid"] != os.getpid()
    assert info["in_sandbox"] is True and info["threads"] == 1
    assert not in_sandbox()


def test_progress_reaches_the_parent(warm_sandbox: float) -> None:
    seen: list[int] = []
    assert run_sandboxed(tasks.count_with_progress, 5, result=int, progress=seen.append) == 5
    assert seen == [0, 1, 2, 3, 4]


def test_a_warm_call_forks_from_the_warm_server(warm_sandbox: float) -> None:
    # What makes a warm call cheap: the child is forked by the one running fork server, which
    # imported torch before (a cold torch import alone takes about 2 s).
    from multiprocessing import forkserver

    first = run_sandboxed(tasks.fork_origin, result=dict[str, int | bool])
    second = run_sandboxed(tasks.fork_origin, result=dict[str, int | bool])
    server = forkserver._forkserver._forkserver_pid  # type: ignore[attr-defined]
    assert first["parent"] == second["parent"] == server != os.getpid()
    assert first["torch_loaded"] is True and second["torch_loaded"] is True


def _process_gone(pid: int) -> bool:
    """No process `pid` runs any more (none at all, or a zombie waiting to be reaped)."""
    try:
        with open(f"/proc/{pid}/stat", "rb") as stat:
            return stat.read().rsplit(b")", 1)[1].split()[0] in (b"Z", b"X")
    except FileNotFoundError:
        return True


def test_cpu_limit(warm_sandbox: float) -> None:
    # A generous wall clock, so that on a busy machine the CPU limit is what fires.
    limits = SandboxLimits(cpu_seconds=1, wall_seconds=60)
    with pytest.raises(SandboxTimeout, match="CPU time"):
        run_sandboxed(tasks.spin_forever, result=None, limits=limits)


def test_wall_clock_limit(warm_sandbox: float) -> None:
    pids: list[int] = []
    # The message names the wall-clock limit and its value, not the CPU limit.
    with pytest.raises(SandboxTimeout, match="ran longer than 0.5 s") as stopped:
        run_sandboxed(tasks.report_pid_then_sleep, result=None, progress=pids.append,
                      limits=SandboxLimits(cpu_seconds=60, wall_seconds=0.5))
    assert "CPU" not in str(stopped.value)
    assert len(pids) == 1 and _process_gone(pids[0])  # killed, not left to sleep its hour


def test_memory_limit(tight_limits: SandboxLimits) -> None:
    assert run_sandboxed(tasks.allocate_mb, 64, result=int,
                         limits=tight_limits) == 64 * 1024 * 1024
    with pytest.raises(SandboxMemoryExceeded, match="256 MB"):
        run_sandboxed(tasks.allocate_mb, 1024, result=int, limits=tight_limits)


def test_no_file_can_be_created(tight_limits: SandboxLimits, tmp_path: Path) -> None:
    target = tmp_path / "escaped.txt"
    with pytest.raises(SandboxError):
        run_sandboxed(tasks.write_file, str(target), result=None, limits=tight_limits)
    assert not target.exists()


def test_exit_is_a_crash(tight_limits: SandboxLimits) -> None:
    with pytest.raises(SandboxCrashed, match="exit code 3"):
        run_sandboxed(tasks.hard_exit, 3, result=None, limits=tight_limits)


def test_errors_come_back_as_a_class_never_as_text(warm_sandbox: float) -> None:
    with pytest.raises(SandboxError, match="failed with a ValueError") as caught:
        run_sandboxed(tasks.raise_with_secret, "SENTINEL-4471", result=None)
    assert "SENTINEL" not in str(caught.value)
    # Our own errors come back by code, with the parent's sentence and typed parameters.
    with pytest.raises(TrainingError, match="at batch 7;"):
        run_sandboxed(tasks.raise_training_error, result=None)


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
    ("import os", hostile(init="import os; os.system('true')"), "ImportError"),
    ("import subprocess", hostile(forward="import subprocess; return tiles"), "ImportError"),
    ("open", hostile(forward="open('/tmp/x', 'w'); return tiles"), "NameError"),
    ("exit()", hostile(forward="exit(); return tiles"), "NameError"),
    ("eval", hostile(forward="return eval('tiles')"), "NameError"),
    ("getattr game", hostile(forward="return getattr(tiles, 'numpy')()"), "NameError"),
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
    assert run_sandboxed(tasks.add, 1, 2, result=int) == 3
    assert list(tmp_path.iterdir()) == []


def test_syscall_filter_refuses_actions_on_the_machine(tight_limits: SandboxLimits,
                                                       tmp_path: Path) -> None:
    victim = tmp_path / "keep-me"
    victim.write_text("precious")
    victim.chmod(0o600)
    outcomes = run_sandboxed(tasks.try_forbidden_actions, os.getpid(), str(victim),
                             result=dict[str, str], limits=tight_limits)
    assert outcomes["thread"] == "done"
    for name in ("kill_parent", "fork", "unlink", "rename", "chmod", "socket"):
        assert outcomes[name] == "PermissionError", (name, outcomes)
    assert victim.read_text() == "precious" and victim.stat().st_mode & 0o777 == 0o600


# --- the operating system is the boundary: what code with full Python in the child meets ------


def test_a_pickle_from_the_child_is_never_loaded(tight_limits: SandboxLimits,
                                                 tmp_path: Path) -> None:
    marker = tmp_path / "unpickled"
    with pytest.raises(SandboxProtocolError, match="not a valid answer"):
        run_sandboxed(tasks.send_pickle, str(marker), result=Any, limits=tight_limits)
    assert not marker.exists()


@pytest.mark.parametrize("kind", ["magic", "header", "nesting", "blob"])
def test_malformed_messages_stop_the_child(kind: str, tight_limits: SandboxLimits) -> None:
    # The child sleeps for an hour after the garbage: had the parent not stopped it on
    # reading the garbage, the 6 s wall limit would have raised SandboxTimeout instead.
    with pytest.raises(SandboxProtocolError):
        run_sandboxed(tasks.send_garbage, kind, result=Any, limits=tight_limits)


def test_an_oversized_message_is_refused_before_it_is_read(tight_limits: SandboxLimits) -> None:
    with pytest.raises(SandboxProtocolError, match="longer than 64 MB"):
        run_sandboxed(tasks.send_oversized, result=Any, limits=tight_limits)


def test_a_result_that_does_not_fit_its_schema_is_refused(warm_sandbox: float) -> None:
    with pytest.raises(SandboxProtocolError, match="schema"):
        run_sandboxed(tasks.add, 2, 3, result=str)
    with pytest.raises(SandboxProtocolError, match="schema"):
        run_sandboxed(tasks.where_am_i, result=dict[str, str])


def test_the_child_is_nobody_in_an_empty_root(warm_sandbox: float) -> None:
    if os.geteuid() != 0:
        pytest.skip("dropping to another user needs root (a user namespace is used otherwise)")
    info = run_sandboxed(tasks.where_am_i_really, result=dict[str, Any])
    assert (info["uid"], info["gid"]) == (65534, 65534)
    assert info["cwd"] == "/"
    for name in ("listdir_root", "read_passwd", "stat_passwd"):
        assert info[name] == "PermissionError", (name, info)
    # stdin/stdout/stderr on /dev/null and the result pipe: nothing else is held.
    assert len(info["fds"]) == 4, info


def test_closing_every_descriptor_reopens_nothing(tight_limits: SandboxLimits,
                                                  tmp_path: Path) -> None:
    target = tmp_path / "created"
    outcomes = run_sandboxed(tasks.close_everything_then_open, str(target),
                             result=dict[str, str], limits=tight_limits)
    # CPython reports setrlimit's EPERM as a ValueError ("not allowed to raise maximum limit").
    assert outcomes.pop("change_limit") == "ValueError", outcomes
    for name, outcome in outcomes.items():
        assert outcome == "PermissionError", (name, outcomes)
    assert not target.exists()


def test_a_kill_from_outside_is_a_crash_not_a_timeout(tight_limits: SandboxLimits) -> None:
    # What the OOM killer or a container's memory limit does: it may be retried, and it does
    # not blame the participant's code for a CPU limit it never reached.
    with pytest.raises(SandboxCrashed, match="SIGKILL"):
        run_sandboxed(tasks.kill_myself_in, 0.2, result=None, limits=tight_limits)


def test_required_isolation_refuses_to_run_without_it(warm_sandbox: float) -> None:
    limits = SandboxLimits(isolation=False, require_isolation=True)
    assert run_sandboxed(tasks.add, 1, 1, result=int, limits=limits) == 2  # nothing to miss
    if os.geteuid() == 0:
        assert run_sandboxed(tasks.add, 1, 1, result=int,
                             limits=SandboxLimits(require_isolation=True)) == 2


NOT_ROOT_SCRIPT = '''
import json, os
from interpretrt.policy.sandbox import SandboxLimits, run_sandboxed
from tests.policy import tasks
if __name__ == "__main__":
    info = run_sandboxed(tasks.where_am_i_really, result=dict,
                         limits=SandboxLimits(require_isolation=True))
    print(json.dumps({"outer_uid": os.geteuid(), **info}))
'''


def test_a_worker_that_is_not_root_gets_a_user_namespace(tmp_path: Path) -> None:
    """A worker as an ordinary user (uid 1000 here, in a user namespace of the test's own):
    its children enter a user namespace of their own with the same empty root."""
    unshare = shutil.which("unshare")
    if unshare is None:
        pytest.skip("util-linux's unshare is not installed")
    script = tmp_path / "not_root.py"
    script.write_text(NOT_ROOT_SCRIPT)
    root = Path(__file__).resolve().parents[2]
    done = subprocess.run(
        [unshare, "--user", "--map-user=1000", "--map-group=1000", sys.executable, str(script)],
        capture_output=True, text=True, timeout=180, cwd=root,
        env={**os.environ, "PYTHONPATH": str(root)})
    if done.returncode != 0 and "unshare failed" in done.stderr:
        pytest.skip(f"this kernel refuses user namespaces: {done.stderr.strip()}")
    assert done.returncode == 0, done.stderr[-2000:]
    info = json.loads(done.stdout.strip().splitlines()[-1])
    assert info["outer_uid"] == 1000
    for name in ("listdir_root", "read_passwd", "stat_passwd"):
        assert info[name] == "PermissionError", (name, info)
    assert len(info["fds"]) == 4, info


def test_the_fork_servers_pipes_are_out_of_reach(warm_sandbox: float) -> None:
    from multiprocessing import forkserver

    server = forkserver._forkserver._forkserver_pid  # type: ignore[attr-defined]
    assert run_sandboxed(tasks.scribble_on_inherited_fds, result=int) == 0
    assert run_sandboxed(tasks.add, 1, 1, result=int) == 2
    assert forkserver._forkserver._forkserver_pid == server  # type: ignore[attr-defined]


def test_the_children_never_hold_the_workers_secrets(tmp_path: Path) -> None:
    """The fork server starts with a narrow environment: a secret of the worker's is neither
    in a child's `os.environ` nor in the environment block of its memory."""
    script = tmp_path / "worker_with_a_secret.py"
    script.write_text(SECRET_SCRIPT)
    root = Path(__file__).resolve().parents[2]
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=180, cwd=root,
                          env={**os.environ, "PYTHONPATH": str(root),
                               "INTERPRET_STORE_TOKEN": "SECRET-3e1f"})
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["parent_still_has_it"] is True
    assert report["child_environ"] is False and report["server_memory"] is False


SECRET_SCRIPT = '''
import json, os
from multiprocessing import forkserver
from interpretrt.policy.sandbox import run_sandboxed
from tests.policy import tasks
if __name__ == "__main__":
    child = run_sandboxed(tasks.environment_names, result=list)
    pid = forkserver._forkserver._forkserver_pid
    with open(f"/proc/{pid}/environ", "rb") as block:
        server = b"SECRET-3e1f" in block.read()
    print(json.dumps({"child_environ": "INTERPRET_STORE_TOKEN" in child,
                      "server_memory": server,
                      "parent_still_has_it": os.environ.get("INTERPRET_STORE_TOKEN") ==
                      "SECRET-3e1f"}))
'''
