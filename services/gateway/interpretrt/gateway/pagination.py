"""Pages of the gateway's lists: `?limit=` and `?after=` in, `Link: <...>; rel="next"` out.

A list route answers at most `limit` items (default `DEFAULT_PAGE_ITEMS`) after the item whose
id is `after`, in the list's order. When more follow, the `Link` header (RFC 8288, as GitHub's
API does it) names the next page as a URL relative to the gateway, so a client follows it until
there is none; the body stays a plain JSON list, as before pages existed. The gateway asks the
store for one item more than the page holds: that item tells whether a next page exists without
counting the list (docs/api.md, "Pages").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated, Protocol, TypeVar

from fastapi import Depends, Query, Request, Response

from interpretrt.store_api.schemas import MAX_PAGE_ITEMS, MAX_ROW_ID

#: Items a page holds when the client does not say: more than a participant's own lists hold in
#: a study, so the pages of the paper's procedure are always one.
DEFAULT_PAGE_ITEMS = 100


class HasId(Protocol):
    @property
    def id(self) -> int: ...


ItemT = TypeVar("ItemT", bound=HasId)


@dataclass(frozen=True)
class PageQuery:
    """What the client asked for: `limit` items after the id `after` (None: from the start)."""

    limit: int
    after: int | None

    @property
    def fetch(self) -> int:
        """Items to ask the store for: one more than the page, to learn whether more follow."""
        return self.limit + 1


async def page_query(
    limit: Annotated[int, Query(ge=1, le=MAX_PAGE_ITEMS,
                                description="Most items in this page.")] = DEFAULT_PAGE_ITEMS,
    after: Annotated[int | None, Query(ge=0, le=MAX_ROW_ID, description=(
        "The id of the last item of the previous page (from its `Link: rel=\"next\"`)."))] = None,
) -> PageQuery:
    return PageQuery(limit, after)


PageQueryDep = Annotated[PageQuery, Depends(page_query)]


def paged(items: Sequence[ItemT], page: PageQuery, request: Request,
          response: Response) -> list[ItemT]:
    """The page's items; when more follow, a `Link` header names the next page."""
    if len(items) <= page.limit:
        return list(items)
    shown = list(items[:page.limit])
    following = request.url.include_query_params(after=shown[-1].id, limit=page.limit)
    response.headers["Link"] = f'<{following.path}?{following.query}>; rel="next"'
    return shown
