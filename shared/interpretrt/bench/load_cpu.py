"""CPU-seconds of the system's own processes, by role, for the load bench (psutil over /proc).

The system the bench starts runs as children of the bench's process (the launcher's children),
so its processes are exactly the bench's descendants. Each is given the role of its nearest
ancestor that the command line names: `worker:<queue>` (a Celery worker, its sandbox fork server
and the sandboxed children), `gateway`, `store`, `simulator`, `reconciler`, `redis`. A role's
CPU-seconds are user + system time of its live processes plus the children's times they have
reaped, so a sandbox child that came and went between two samples is still counted (in the
parent that waited for it).

The machine's busy CPU (`/proc/stat`) is sampled beside it: what the other work on a shared
machine used is the difference.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import psutil

#: Command-line markers of each role, checked in order.
_MARKERS = (("interpretrt.gateway", "gateway"), ("interpretrt.store", "store"),
            ("interpretrt.simulator", "simulator"), ("interpretrt.jobs.reconciler", "reconciler"),
            ("redis-server", "redis"))


def role_of(cmdline: list[str]) -> str | None:
    """The role a command line names, or None (a helper process: the role of its parent)."""
    if any("celery" in part for part in cmdline[:3]) and "worker" in cmdline and "-Q" in cmdline:
        index = cmdline.index("-Q")
        return f"worker:{cmdline[index + 1]}" if index + 1 < len(cmdline) else "worker"
    joined = " ".join(cmdline[:4])
    for marker, role in _MARKERS:
        if marker in joined:
            return role
    return None


def _tree_seconds(times: psutil._common.pcputimes) -> float:
    return float(times.user + times.system + times.children_user + times.children_system)


@dataclass
class CpuSample:
    """Cumulative CPU-seconds per role, the machine's busy core-seconds, the bench's own."""

    roles: dict[str, float] = field(default_factory=dict)
    machine_busy_s: float = 0.0
    bench_s: float = 0.0
    #: The nice value of each role's process that the launcher started (the workers' priority).
    nice: dict[str, int] = field(default_factory=dict)

    def minus(self, earlier: CpuSample) -> CpuSample:
        roles = {role: max(0.0, value - earlier.roles.get(role, 0.0))
                 for role, value in self.roles.items()}
        return CpuSample(roles, max(0.0, self.machine_busy_s - earlier.machine_busy_s),
                         max(0.0, self.bench_s - earlier.bench_s), dict(self.nice))

    def of(self, prefix: str) -> float:
        """CPU-seconds of every role starting with `prefix` (`worker:` is all the workers)."""
        return sum(value for role, value in self.roles.items() if role.startswith(prefix))

    @property
    def system_s(self) -> float:
        return sum(self.roles.values())


def _machine_busy_s() -> float:
    times = psutil.cpu_times()
    idle = times.idle + getattr(times, "iowait", 0.0)
    return float(sum(times) - idle)


class SystemCpu:
    """Samples the CPU of the processes under `root_pid` (default: this process), by role."""

    def __init__(self, root_pid: int | None = None) -> None:
        self.root = psutil.Process(root_pid or os.getpid())
        self._roles: dict[int, str] = {}

    def _role(self, process: psutil.Process, parents: dict[int, int]) -> str:
        if process.pid in self._roles:
            return self._roles[process.pid]
        try:
            role = role_of(process.cmdline())
        except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
            role = None
        if role is None:
            parent = parents.get(process.pid)
            role = "other" if parent in (None, self.root.pid) else self._role(
                psutil.Process(parent), parents)
        self._roles[process.pid] = role
        return role

    def sample(self) -> CpuSample:
        sample = CpuSample(machine_busy_s=_machine_busy_s())
        own = self.root.cpu_times()
        sample.bench_s = float(own.user + own.system)
        try:
            processes = self.root.children(recursive=True)
        except psutil.NoSuchProcess:
            return sample
        parents: dict[int, int] = {}
        for process in processes:
            try:
                parents[process.pid] = process.ppid()
            except psutil.NoSuchProcess:
                continue
        for process in processes:
            try:
                role = self._role(process, parents)
                seconds = _tree_seconds(process.cpu_times())
                if parents.get(process.pid) == self.root.pid:  # a launcher's child
                    sample.nice.setdefault(role, process.nice())
            except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
                continue
            sample.roles[role] = sample.roles.get(role, 0.0) + seconds
        return sample

    def worker_pids(self) -> list[int]:
        """The Celery workers' own processes (the launcher's children on a queue)."""
        pids = []
        for process in self.root.children(recursive=True):
            try:
                if (role_of(process.cmdline()) or "").startswith("worker"):
                    pids.append(process.pid)
            except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
                continue
        return pids

    def renice(self, value: int) -> int:
        """Set the nice value of every worker and everything under it; how many were set."""
        count = 0
        for pid in self.worker_pids():
            try:
                worker = psutil.Process(pid)
                for process in (worker, *worker.children(recursive=True)):
                    process.nice(value)
                    count += 1
            except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
                continue
        return count
