"""What the experimenter's study routes read from the store, shared by the live view, the
participant detail, the exports and the analysis input.

The store lists most rows per participant, so a study-wide view asks one question per
participant; `gather_capped` keeps those in flight together under a small cap, so a large
study neither waits on them one by one nor floods the store.
"""

from __future__ import annotations

import asyncio
from collections.abc import Awaitable, Callable, Iterable
from typing import TypeVar

from interpretrt.gateway.errors import ApiError
from interpretrt.gateway.state import GatewayState
from interpretrt.store_api import schemas as store
from interpretrt.store_api.errors import NotFound

#: Store requests a study-wide read keeps in flight at once.
STORE_CONCURRENCY = 16
T = TypeVar("T")


def missing(kind: str, record_id: int) -> ApiError:
    return ApiError(404, "not_found", f"there is no {kind} with id {record_id}",
                    {"kind": kind, "id": record_id})


async def study_and_participants(state: GatewayState,
                                 study_id: int) -> tuple[store.Study, list[store.Participant]]:
    """The study and its participants in enrolment order; a 404 naming the study if unknown."""
    try:
        study, participants = await asyncio.gather(state.store.get_study(study_id),
                                                   state.store.list_participants(study_id))
    except NotFound:
        raise missing("study", study_id) from None
    return study, participants


async def gather_capped(calls: Iterable[Callable[[], Awaitable[T]]]) -> list[T]:
    """Run the calls concurrently, at most `STORE_CONCURRENCY` at a time, in their order."""
    gate = asyncio.Semaphore(STORE_CONCURRENCY)

    async def one(call: Callable[[], Awaitable[T]]) -> T:
        async with gate:
            return await call()

    return list(await asyncio.gather(*(one(call) for call in calls)))


async def no_rows() -> list[T]:
    """An awaitable empty listing (a baseline participant's instructions)."""
    return []
