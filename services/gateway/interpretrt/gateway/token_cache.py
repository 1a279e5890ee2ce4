"""A short-lived cache of participant tokens: who a token belongs to, for a few seconds.

Every participant request needs its token checked, which is a round trip to the store; under a
full study's load that hop is most of a read's latency. A token's owner never changes, so the
cache keeps (hash of token) -> participant identity for `ttl_s` seconds. Only the identity is
trusted from it (id, study, condition); routes read counters such as `tested_count` fresh.
Joining again through this gateway drops the participant's entries at once; another gateway
replica's cached copy of the old token lives at most `ttl_s` longer (0 turns the cache off).
"""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass

from interpretrt.store_api.schemas import Participant

_MAX_ENTRIES = 10_000


@dataclass
class _Entry:
    participant: Participant
    expires: float


class TokenCache:
    def __init__(self, ttl_s: float) -> None:
        self.ttl_s = ttl_s
        self._entries: dict[str, _Entry] = {}

    @staticmethod
    def _key(token: str) -> str:
        # Keyed by a hash so the gateway's memory never holds tokens themselves.
        return hashlib.sha256(token.encode()).hexdigest()

    def get(self, token: str) -> Participant | None:
        if self.ttl_s <= 0:
            return None
        entry = self._entries.get(self._key(token))
        if entry is None or entry.expires < time.monotonic():
            return None
        return entry.participant

    def put(self, token: str, participant: Participant) -> None:
        if self.ttl_s <= 0:
            return
        if len(self._entries) >= _MAX_ENTRIES:
            now = time.monotonic()
            self._entries = {k: e for k, e in self._entries.items() if e.expires >= now}
            if len(self._entries) >= _MAX_ENTRIES:
                self._entries.pop(next(iter(self._entries)))
        self._entries[self._key(token)] = _Entry(participant, time.monotonic() + self.ttl_s)

    def forget_participant(self, participant_id: int) -> None:
        self._entries = {key: entry for key, entry in self._entries.items()
                         if entry.participant.id != participant_id}
