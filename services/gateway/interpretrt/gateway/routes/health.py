"""`GET /health` (and `/api/v1/health`): the gateway answers; `?deep=1` also asks the store."""

from __future__ import annotations

from fastapi import APIRouter, Request

from interpretrt.gateway.errors import ApiError
from interpretrt.gateway.schemas import Health
from interpretrt.gateway.state import get_state

router = APIRouter(tags=["health"])


@router.get("/health", response_model=Health)
@router.get("/api/v1/health", response_model=Health, include_in_schema=False)
async def health(request: Request, deep: bool = False) -> Health:
    if deep:
        state = get_state(request)
        try:
            await state.store.health()
        except Exception as error:  # any failure to reach the store means "not ready"
            raise ApiError(503, "unavailable", f"the store does not answer: {error}") from error
    return Health()
