"""Keeping `interpret up` running: a child that exits on its own is started again, alone.

Each crash is one line (which child, its exit code or signal, when it comes back); the restart
waits 1 s, 2 s, 4 s ... up to `restart_max_s` (30 s), and the wait starts again at 1 s once the
child has stayed up `restart_reset_after_s` (a minute). A child that crashes `failing_crashes`
times (5) within `failing_window_s` (2 minutes) is reported as failing, with its log's tail, and
is still restarted, every `restart_max_s`: the rest of the system keeps serving (the reconciler
sends a dead worker's jobs again once a worker is back), and the person watching decides whether
to stop it. The other children are never touched.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from interpretrt.launcher import health
from interpretrt.launcher.children import Child, describe_exit
from interpretrt.launcher.settings import LauncherSettings

if TYPE_CHECKING:
    from interpretrt.launcher.stack import Stack

Say = Callable[[str], None]


@dataclass(frozen=True)
class RestartPolicy:
    """How long to wait before a restart, and when a child counts as failing."""

    initial_s: float = 1.0
    max_s: float = 30.0
    reset_after_s: float = 60.0
    failing_crashes: int = 5
    failing_window_s: float = 120.0

    @classmethod
    def from_settings(cls, settings: LauncherSettings) -> RestartPolicy:
        return cls(settings.restart_initial_s, settings.restart_max_s,
                   settings.restart_reset_after_s, settings.failing_crashes,
                   settings.failing_window_s)


@dataclass
class CrashHistory:
    """One child's recent crashes: the backoff step and whether it is failing."""

    policy: RestartPolicy
    consecutive: int = 0
    crashes: deque[float] = field(default_factory=deque)
    failing: bool = False

    def record(self, now: float, uptime_s: float) -> float:
        """Note a crash after `uptime_s` seconds up; the seconds to wait before the restart."""
        if uptime_s >= self.policy.reset_after_s:
            self.consecutive = 0
        self.consecutive += 1
        self.crashes.append(now)
        while self.crashes and now - self.crashes[0] > self.policy.failing_window_s:
            self.crashes.popleft()
        self.failing = len(self.crashes) >= self.policy.failing_crashes
        if self.failing:
            return self.policy.max_s
        return min(self.policy.initial_s * 2.0 ** (self.consecutive - 1), self.policy.max_s)


class Supervisor:
    """Called every half second by `run_stack`: notices exits, restarts children when due."""

    def __init__(self, stack: Stack, say: Say, policy: RestartPolicy,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.stack, self.say, self.policy, self.clock = stack, say, policy, clock
        self.histories: dict[str, CrashHistory] = {}
        self.due: dict[str, float] = {}
        self.awaiting_health: set[str] = set()

    def tick(self) -> None:
        if self.stack.watchdog is not None and self.stack.watchdog.revive():
            self.say(f"the watchdog had exited: started it again (pid {self.stack.watchdog.pid})")
        now = self.clock()
        for index, child in enumerate(self.stack.children):
            name = child.spec.name
            if name in self.due:
                if now >= self.due[name]:
                    del self.due[name]
                    self._restart(index)
            elif not child.running():
                self._crashed(child, now)
            else:
                self._check_running(child, now)

    def _crashed(self, child: Child, now: float) -> None:
        name = child.spec.name
        code = child.process.returncode
        uptime = now - child.started_at
        self.stack.release(child)  # what is left of its process group goes too
        history = self.histories.setdefault(name, CrashHistory(self.policy))
        delay = history.record(now, uptime)
        self.due[name] = now + delay
        self.awaiting_health.discard(name)
        self.say(f"{name} (pid {child.pid}) exited with {describe_exit(code)} after "
                 f"{uptime:.0f} s up; restarting it in {delay:.3g} s (log {child.log_path})")
        if history.failing:
            self.say(f"{name} is FAILING: {len(history.crashes)} crashes within "
                     f"{self.policy.failing_window_s:.0f} s; still restarting it every "
                     f"{self.policy.max_s:.3g} s (Ctrl-C stops everything). Its log ends:\n"
                     f"{child.log_tail()}")

    def _restart(self, index: int) -> None:
        child = self.stack.restart(index)
        self.say(f"restarted {child.spec.name} (pid {child.pid}, log {child.log_path})")
        if child.spec.health_url:
            self.awaiting_health.add(child.spec.name)

    def _check_running(self, child: Child, now: float) -> None:
        name = child.spec.name
        if name in self.awaiting_health and child.spec.health_url and health.http_ok(
                child.spec.health_url)():
            self.awaiting_health.discard(name)
            self.say(f"{name} answers {child.spec.health_url} again")
        history = self.histories.get(name)
        if history is not None and history.failing and (
                now - child.started_at >= self.policy.reset_after_s):
            history.failing = False
            self.say(f"{name} has stayed up {self.policy.reset_after_s:.0f} s: no longer failing")
