"""The session store: the source of truth of the InterPReT service.

It keeps studies, participants, their agents, instructions, demonstrations, policies, rollouts,
evaluation results, the performance history and the jobs the workers run. Redis only carries
work; anything that must survive a restart lives here.

This package re-exports what callers need: the clients and the error hierarchy. They import
httpx and pydantic only; the server side (`app`, `models`, `migrate`, SQLAlchemy, FastAPI) is
imported from its modules by whoever runs the store:

- `interpretrt.store.client.StoreClient` / `AsyncStoreClient`: the httpx clients of the API.
- `interpretrt.store.schemas`: the pydantic models the API and the clients share.
- `interpretrt.store.errors`: `StoreError` and its subclasses.
- `interpretrt.store.app.create_app()`: the FastAPI application.
- `python -m interpretrt.store`: run the migrations, then serve with uvicorn.
"""

from interpretrt.store.client import AsyncStoreClient, StoreClient, StoreClientSettings
from interpretrt.store.errors import (
    Conflict,
    InvalidInput,
    NotFound,
    StoreError,
    Unauthorized,
    Unavailable,
)

__all__ = [
    "AsyncStoreClient",
    "Conflict",
    "InvalidInput",
    "NotFound",
    "StoreClient",
    "StoreClientSettings",
    "StoreError",
    "Unauthorized",
    "Unavailable",
]
