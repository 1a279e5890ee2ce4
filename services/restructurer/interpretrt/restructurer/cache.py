"""The restructure result cache: an unchanged prompt is not sent again.

Results are keyed by (provider, model, prompt) hashed with SHA-256 and kept in one SQLite file in
the configured folder. SQLite in WAL mode with a busy timeout makes it safe for several worker
processes at once; a write is one INSERT OR REPLACE, so a reader never sees half a result.

Within one process (the threads of a restructure worker) `ResultCache.only_one_asks(key)` lets one
thread at a time look a key up and fill it: participants who send the same prompt together wait
for the first one's answer instead of each paying for an LLM call of minutes. Across processes two
callers may still both ask; the later write replaces the earlier, equally good one.
"""

from __future__ import annotations

import hashlib
import json
import sqlite3
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

CACHE_FILE = "restructure-cache.sqlite3"
SCHEMA_VERSION = 1

#: One lock per (cache file, key) that a thread of this process is filling, with how many
#: threads hold or wait for it (the entry goes when the last one leaves).
_filling: dict[tuple[Path, str], tuple[threading.Lock, int]] = {}
_filling_guard = threading.Lock()


def cache_key(provider: str, model: str, prompt: Any) -> str:
    """A stable key for (provider, model, prompt); ``prompt`` is any JSON-able value."""
    payload = json.dumps({"v": SCHEMA_VERSION, "provider": provider, "model": model,
                          "prompt": prompt}, sort_keys=True, ensure_ascii=False)
    return hashlib.sha256(payload.encode("utf-8")).hexdigest()


class ResultCache:
    """Get and put JSON values by key in ``<folder>/restructure-cache.sqlite3``."""

    def __init__(self, folder: Path) -> None:
        self.path = Path(folder) / CACHE_FILE

    @contextmanager
    def _connect(self) -> Iterator[sqlite3.Connection]:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        conn = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
        try:
            conn.execute("PRAGMA journal_mode=WAL")
            conn.execute("PRAGMA busy_timeout=30000")
            conn.execute("CREATE TABLE IF NOT EXISTS results (key TEXT PRIMARY KEY, "
                         "provider TEXT NOT NULL, model TEXT NOT NULL, value TEXT NOT NULL, "
                         "created REAL NOT NULL)")
            yield conn
        finally:
            conn.close()

    @contextmanager
    def only_one_asks(self, key: str) -> Iterator[None]:
        """Around "get, else compute and put": other threads of this process that enter it with
        the same key wait until this one has left (and then find its result)."""
        slot = (self.path, key)
        with _filling_guard:
            lock, users = _filling.get(slot, (threading.Lock(), 0))
            _filling[slot] = (lock, users + 1)
        try:
            with lock:
                yield
        finally:
            with _filling_guard:
                lock, users = _filling[slot]
                if users == 1:
                    del _filling[slot]
                else:
                    _filling[slot] = (lock, users - 1)

    def get(self, key: str) -> dict[str, Any] | None:
        with self._connect() as conn:
            row = conn.execute("SELECT value FROM results WHERE key = ?", (key,)).fetchone()
        if row is None:
            return None
        try:
            value = json.loads(row[0])
        except json.JSONDecodeError:
            return None  # a damaged row is a miss; the next put replaces it
        return value if isinstance(value, dict) else None

    def put(self, key: str, provider: str, model: str, value: dict[str, Any]) -> None:
        text = json.dumps(value, sort_keys=True, ensure_ascii=False)
        with self._connect() as conn:
            conn.execute("INSERT OR REPLACE INTO results (key, provider, model, value, created) "
                         "VALUES (?, ?, ?, ?, ?)", (key, provider, model, text, time.time()))

    def __len__(self) -> int:
        with self._connect() as conn:
            return int(conn.execute("SELECT COUNT(*) FROM results").fetchone()[0])
