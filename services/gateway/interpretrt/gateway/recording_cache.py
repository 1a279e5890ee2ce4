"""HTTP caching of recordings: a demonstration's npz and a drive's trajectory never change once
stored, so a browser need not download them again on every page load.

The home page draws a thumbnail of every demonstration and test drive on each load; without
caching those downloads were a quarter to a half of a lab's reads (docs/benchmarks.md, "interpret
bench load"). Two mechanisms, because a URL's id alone does not name the bytes for ever — SQLite
may give a deleted row's id to the next one, and a lab that starts a fresh database serves new
recordings under the old ids to browsers that kept the old ones:

- A demonstration asked for as `.../npz?v=<its sha256>` names its content: the answer may be kept
  for a year without asking again (`immutable`). The same answer for another `v` (or none) must be
  revalidated.
- Every recording carries an `ETag` (a demonstration's sha256; a drive's id and creation time),
  and a request whose `If-None-Match` holds it gets `304 Not Modified` without its bytes being
  read from the store — after the ownership check, which every answer needs.

`private`: the answers are a participant's own and may sit in their browser only, never in a
shared cache between the gateway and them.
"""

from __future__ import annotations

from collections.abc import Awaitable, Callable
from datetime import datetime

from fastapi import Request, Response

#: A year: as long as `immutable` may mean in practice.
IMMUTABLE = "private, max-age=31536000, immutable"
#: Keep it, but ask (with `If-None-Match`) before using it again.
REVALIDATE = "private, no-cache"
NPZ = "application/octet-stream"


def demonstration_etag(sha256: str) -> str:
    return f'"{sha256}"'


def rollout_etag(rollout_id: int, created_at: datetime) -> str:
    """A drive's tag: its id and its creation time to the microsecond, which a reused id does not
    repeat."""
    return f'"r{rollout_id}-{int(created_at.timestamp() * 1_000_000)}"'


def _matches(request: Request, etag: str) -> bool:
    header = request.headers.get("if-none-match")
    if not header:
        return False
    tags = {tag.strip().removeprefix("W/") for tag in header.split(",")}
    return "*" in tags or etag in tags


async def recording(request: Request, etag: str, read: Callable[[], Awaitable[bytes]], *,
                    immutable: bool = False, headers: dict[str, str] | None = None) -> Response:
    """The recording's bytes (read only when the client does not hold them) with its caching
    headers; call it after the ownership check."""
    cache = {"ETag": etag, "Cache-Control": IMMUTABLE if immutable else REVALIDATE}
    if _matches(request, etag):
        return Response(status_code=304, headers=cache)
    return Response(await read(), media_type=NPZ, headers={**cache, **(headers or {})})
