"""Which store calls a worker may repeat while the store does not answer, and how long it waits.

A store restart (a deploy, a crash and `interpret up` restarting it) takes a few seconds. A worker
that gave up on its first refused connection would fail the participant's job, or leave it for
the reconciler after a heartbeat window; one that waits a little and tries again finishes it.
What makes a repeat safe depends on whether the first try may have reached the store:

- **Never sent** (the connection was refused or could not be opened): the store saw nothing, so
  any call may be tried again.
- **Sent, no answer** (the store died mid-request, a read timed out, a proxy answered 502, 503 or
  504): the first try may have been applied. Only calls whose repeat changes nothing are sent
  again; `replay_reason` names them with the reason, and everything else fails at once.

Calls that are never repeated, even unsent, are progress reports: the stage's next report or the
heartbeat thread's next beat is their retry, and a stage must not stall on its progress bar.
"""

from __future__ import annotations

import json
import random
import re
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import httpx

from interpretrt.jobs.settings import JobsSettings
from interpretrt.store_api.client import UNREACHABLE
from interpretrt.store_api.errors import Unavailable

#: Answers of a proxy in front of the store that mean "the store is not there right now".
TRANSIENT_STATUSES = frozenset({502, 503, 504})

#: What httpx raises when no connection was made: the request never left this process.
UNSENT_ERRORS: tuple[type[Exception], ...] = (httpx.ConnectError, httpx.ConnectTimeout,
                                              httpx.PoolTimeout)


def _route(method: str, pattern: str) -> tuple[str, re.Pattern[str]]:
    return method, re.compile(pattern + r"/?")


#: Writes that are idempotent by construction, with the reason; a repeat after an unanswered try
#: returns what the first try did.
IDEMPOTENT_WRITES: tuple[tuple[str, re.Pattern[str], str], ...] = tuple(
    (*_route(method, pattern), reason) for method, pattern, reason in (
        ("POST", r"/jobs/[^/]+/complete",
         "completing a succeeded job again returns it unchanged"),
        ("POST", r"/jobs/[^/]+/fail",
         "failing a failed job again is a no-op; a job the first try put back in the queue "
         "refuses the repeat (409), and the caller reads the job back"),
        ("POST", r"/participants/\d+/history",
         "one history entry per policy: a repeat returns the first, under the same claim"),
        ("PATCH", r"/policies/\d+", "sets the same fields to the same values"),
        ("PUT", r"/participants/\d+/submission/evaluation",
         "the first bonus evaluation recorded stands"),
        ("PUT", r"/participants/\d+/submission/evaluation-job",
         "sets one field to the same value"),
        ("PUT", r"/demonstrations/\d+/thumbnail", "stores the same bytes again"),
    ))

#: Creates that are idempotent only when they carry their key: (method, path, where the key is).
KEYED_CREATES: tuple[tuple[str, re.Pattern[str], str, str], ...] = tuple(
    (*_route("POST", pattern), where, reason) for pattern, where, reason in (
        (r"/jobs", "json:id", "a job created again with its id returns the existing job"),
        (r"/participants/\d+/policies", "meta:job_id",
         "one policy per job_id: a repeat returns the first"),
        (r"/policies/\d+/rollouts", "meta:job_id",
         "one rollout per (job_id, purpose): a repeat returns the first"),
    ))

#: Never repeated, not even when unsent: the next progress report or heartbeat is the retry.
NEVER_REPEATED: tuple[tuple[str, re.Pattern[str]], ...] = (
    _route("POST", r"/jobs/[^/]+/progress"),
)

# Not listed, so sent once when the store may have seen them: a claim (the repeat would find the
# first try's claim and be refused, and the job would look held until its heartbeat window
# ran out), a requeue (it counts a re-send), an agent's structure (each PUT is a new version;
# the restructure stage finds its own by `structure_job_id` when the job is run again), an
# evaluation (not keyed; the evaluation stage looks for its job's row when run again).


def _has_key(where: str, kwargs: dict[str, Any]) -> bool:
    kind, name = where.split(":", 1)
    if kind == "json":
        body = kwargs.get("json")
        return isinstance(body, dict) and body.get(name) is not None
    meta = (kwargs.get("data") or {}).get("meta")
    try:
        return isinstance(meta, str) and json.loads(meta).get(name) is not None
    except (ValueError, AttributeError):
        return False


def replay_reason(method: str, path: str, kwargs: dict[str, Any]) -> str | None:
    """Why repeating this call after an unanswered try is harmless, or None if it is not."""
    method = method.upper()
    if method == "GET":
        return "a read"
    for route_method, pattern, reason in IDEMPOTENT_WRITES:
        if method == route_method and pattern.fullmatch(path):
            return reason
    for route_method, pattern, where, reason in KEYED_CREATES:
        if method == route_method and pattern.fullmatch(path) and _has_key(where, kwargs):
            return reason
    return None


def never_repeated(method: str, path: str) -> bool:
    return any(method.upper() == m and pattern.fullmatch(path) for m, pattern in NEVER_REPEATED)


def unsent(exc: Unavailable) -> bool:
    """The request never reached the store (no connection was made)."""
    return exc.code == UNREACHABLE and isinstance(exc.__cause__, UNSENT_ERRORS)


def transient(exc: Unavailable) -> bool:
    """No answer, or a proxy's "not there right now": the store may or may not have applied it.
    A 500 is the store's own answer (a bug, a database error) and is not retried."""
    return exc.code == UNREACHABLE or exc.status in TRANSIENT_STATUSES


@dataclass(frozen=True)
class Backoff:
    """Exponential waits between tries, bounded in all by `total_s`."""

    first_s: float = 0.2
    max_s: float = 5.0
    total_s: float = 60.0
    #: Each wait is scaled by a factor in [1 - jitter, 1 + jitter], so the workers that lost the
    #: store at the same moment do not all come back at the same instant.
    jitter: float = 0.2

    @classmethod
    def from_settings(cls, settings: JobsSettings) -> Backoff | None:
        """The workers' backoff (None when `INTERPRET_JOBS_STORE_RETRY_TOTAL_S` is 0)."""
        if settings.store_retry_total_s <= 0:
            return None
        return cls(settings.store_retry_first_s, settings.store_retry_max_s,
                   settings.store_retry_total_s)

    def waits(self, clock: Callable[[], float] = time.monotonic) -> Iterator[float]:
        """Seconds to wait before each next try, until the budget is spent (measured on
        `clock`, so slow tries count against it too)."""
        deadline = clock() + self.total_s
        wait = self.first_s
        while True:
            left = deadline - clock()
            if left <= 0:
                return
            yield min(left, wait * random.uniform(1 - self.jitter, 1 + self.jitter))
            wait = min(self.max_s, wait * 2)
