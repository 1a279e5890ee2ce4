"""A child-process body for the cache concurrency test (imports only the cache module)."""

from __future__ import annotations

from pathlib import Path

from interpretrt.restructurer.cache import ResultCache


def write_many(folder: str, index: int, count: int = 20) -> None:
    cache = ResultCache(Path(folder))
    for n in range(count):
        cache.put(f"k{index}-{n}", "offline", "m", {"index": index, "n": n})
