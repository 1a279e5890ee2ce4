"""Per-participant limits the gateway enforces: how many test drives and live drives one
participant may have running at once, and how many demonstrations (and bytes of them) they may
store. Each limit is a setting (`GatewaySettings.max_*`) and each refusal says what the limit is.

The counters live in this gateway process: with several gateway replicas a participant's
sessions spread over them may add up to a multiple of a concurrency limit. The demonstration
quota is read from the store, which holds the truth; uploads of one participant are checked and
stored one at a time on a replica, so two at the same instant cannot both slip under it.
"""

from __future__ import annotations

import asyncio
import weakref
from collections import Counter
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from interpretrt.gateway.errors import ApiError
from interpretrt.store_api import schemas as store


class InFlight:
    """At most `limit` concurrent holds per participant; one more is a 429 saying so."""

    def __init__(self, limit: int, code: str, what: str, advice: str) -> None:
        self.limit = limit
        self.code = code
        self.what = what
        self.advice = advice
        self._held: Counter[int] = Counter()

    def refusal(self) -> ApiError:
        plural = "" if self.limit == 1 else "s"
        return ApiError(429, self.code, f"you already have {self.limit} {self.what}{plural} "
                        f"running, the most one participant may have at once: {self.advice}",
                        {"limit": self.limit})

    def acquire(self, participant_id: int) -> None:
        """Take one of the participant's places, or raise the 429 when none is free."""
        if self._held[participant_id] >= self.limit:
            raise self.refusal()
        self._held[participant_id] += 1

    def release(self, participant_id: int) -> None:
        self._held[participant_id] -= 1
        if self._held[participant_id] <= 0:
            del self._held[participant_id]

    @asynccontextmanager
    async def hold(self, participant_id: int) -> AsyncIterator[None]:
        self.acquire(participant_id)
        try:
            yield
        finally:
            self.release(participant_id)


class UploadLocks:
    """One lock per participant, so their uploads are counted and stored one at a time."""

    def __init__(self) -> None:
        self._locks: weakref.WeakValueDictionary[int, asyncio.Lock] = \
            weakref.WeakValueDictionary()

    def of(self, participant_id: int) -> asyncio.Lock:
        lock = self._locks.get(participant_id)
        if lock is None:
            lock = asyncio.Lock()
            self._locks[participant_id] = lock
        return lock


def check_demonstration_quota(existing: list[store.Demonstration], new_bytes: int,
                              max_count: int, max_bytes: int) -> None:
    """Refuse one more demonstration of `new_bytes` when it would pass a limit (409 for the
    number, 413 for the total size), saying what the limit is and how to go on."""
    if len(existing) >= max_count:
        raise ApiError(409, "demonstration_limit",
                       f"you have {len(existing)} demonstrations, the most one participant may "
                       f"store ({max_count}): move the ones you want into 'used' and train with "
                       "those; the experimenter can raise the limit "
                       "(INTERPRET_GATEWAY_MAX_DEMONSTRATIONS)",
                       {"limit": max_count, "count": len(existing)})
    total = sum(record.npz_bytes for record in existing)
    if total + new_bytes > max_bytes:
        raise ApiError(413, "demonstration_quota",
                       f"this demonstration ({new_bytes} bytes) would bring your stored "
                       f"demonstrations to {total + new_bytes} bytes, over the limit of "
                       f"{max_bytes} bytes per participant: send shorter drives; the "
                       "experimenter can raise the limit "
                       "(INTERPRET_GATEWAY_MAX_DEMONSTRATION_BYTES)",
                       {"limit_bytes": max_bytes, "stored_bytes": total})
