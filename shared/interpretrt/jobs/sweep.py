"""What a reconciler pass knows, and its rules for sending a job again (once, not every pass).

Two rules keep the re-sends to one per loss:

- A **running** job the store lists as lost (past its lease or its heartbeat window) is given
  back to the queue (`requeue`) before its message is sent again. From then on it is an
  ordinary queued job with a message, which later passes leave alone.
- A **queued** job is sent again only when it has been queued for the grace period (counted
  from its last (re)send, which `requeue` resets) and Redis holds no live message of it:
  neither one waiting in a queue nor one delivered less than the grace ago. A message
  delivered longer ago than that whose job is still queued went to a worker that died between
  receiving and claiming it (a live worker claims within milliseconds); Redis would hand it out
  again only after its 2-hour visibility timeout.

`LostJobs` adds one more guard for the heartbeat window, which is short: see its docstring.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from datetime import UTC, datetime

from interpretrt.jobs.broker_inspection import BrokerView
from interpretrt.store_api import schemas as s


def age_s(moment: datetime, now: datetime | None = None) -> float:
    """Seconds since `moment` (negative when it lies ahead); naive times are UTC."""
    aware = moment if moment.tzinfo else moment.replace(tzinfo=UTC)
    return ((now or datetime.now(UTC)) - aware).total_seconds()


@dataclass(frozen=True)
class Sweep:
    """The facts one pass decides on."""

    #: Seconds a queued job waits, after its last (re)send, before it may be sent again.
    queued_grace_s: float
    #: Running jobs confirmed lost: give them back and send them again.
    lost: frozenset[str] = frozenset()
    #: What Redis holds; None: nothing is known, every queued job past its grace is sent.
    broker: BrokerView | None = None
    #: The pass's moment on this machine's clock (Unix seconds), for delivery ages.
    now: float = field(default_factory=time.time)

    def resend_queued(self, job: s.Job) -> bool:
        """A queued job past its grace with no live message in Redis."""
        if job.state != "queued" or age_s(job.queued_at) < self.queued_grace_s:
            return False
        return self.broker is None or not self.broker.holds(job.id, self.now,
                                                            self.queued_grace_s)

    def resend_running(self, job: s.Job) -> bool:
        """A running job whose worker is confirmed lost."""
        return job.state == "running" and job.id in self.lost


class LostJobs:
    """Confirms across passes that a job the store lists as lost stays lost.

    A job past its **lease** is taken back on the first pass that sees it: the lease is long,
    and a worker silent for all of it is gone. A job only past its **heartbeat window** (a few
    seconds) is taken back when a pass at least `confirm_s` after the first one that listed it
    still lists it under the same attempt. A store that restarted or paused blinds the workers
    and this reconciler alike; when it answers again, every running job looks silent, and
    taking them all back would restart every stage in flight. The wait gives their workers a
    few beats to renew their claims first. A single pass with no `LostJobs` (`interpret
    reconcile`) confirms at once.
    """

    def __init__(self, confirm_s: float, clock: Callable[[], float] = time.monotonic) -> None:
        self.confirm_s = confirm_s
        self._clock = clock
        self._first_seen: dict[tuple[str, int], float] = {}

    @property
    def unconfirmed(self) -> bool:
        """Some listed job waits for its confirmation (the loop then looks again sooner)."""
        now = self._clock()
        return any(now - seen < self.confirm_s for seen in self._first_seen.values())

    def confirm(self, listed: Iterable[s.Job], now: datetime | None = None) -> frozenset[str]:
        """The ids among `listed` (the store's lost jobs) to take back in this pass."""
        clock = self._clock()
        moment = now or datetime.now(UTC)
        seen: dict[tuple[str, int], float] = {}
        confirmed: set[str] = set()
        for job in listed:
            key = (job.id, job.attempts)
            first = seen[key] = self._first_seen.get(key, clock)
            lease_over = job.deadline is not None and age_s(job.deadline, moment) > 0
            if lease_over or clock - first >= self.confirm_s:
                confirmed.add(job.id)
        self._first_seen = seen  # a job that beat again, or was taken back, is forgotten
        return frozenset(confirmed)
