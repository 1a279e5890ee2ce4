"""The store's API as its callers see it: the one definition the store and its clients share.

The store service (`interpretrt.store`) serves these models and raises these errors; the gateway,
the workers (`interpretrt.jobs`, the trainer, the restructurer) and the simulator send them with
these clients. It imports httpx and pydantic only, never the server (SQLAlchemy, FastAPI,
Alembic) nor torch, so any part can use it without paying for the others:

- `interpretrt.store_api.client.StoreClient` / `AsyncStoreClient`: the httpx clients of the API.
- `interpretrt.store_api.schemas` (and `protocol_schemas`, built on `schema_base`): the pydantic
  models of the requests and responses.
- `interpretrt.store_api.errors`: `StoreError` and its subclasses, raised on both sides.
- `interpretrt.store_api.transport`: the async client's aiohttp transport.
"""

from interpretrt.store_api.client import AsyncStoreClient, StoreClient, StoreClientSettings
from interpretrt.store_api.errors import (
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
