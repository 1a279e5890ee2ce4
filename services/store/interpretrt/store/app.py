"""`create_app()`: the store's FastAPI application, with its database, token guard and errors.

The app never creates tables: the schema belongs to the Alembic migrations, which
`python -m interpretrt.store` runs before it serves.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import Depends, FastAPI

from interpretrt.api_docs import offline_docs_app
from interpretrt.store.database import make_engine
from interpretrt.store.deps import Database, require_token
from interpretrt.store.error_handlers import install_error_handlers
from interpretrt.store.routes import jobs, participants, protocol, results, service, teaching
from interpretrt.store.settings import StoreSettings


def create_app(settings: StoreSettings | None = None) -> FastAPI:
    settings = settings or StoreSettings()
    engine = make_engine(settings.database_url)

    @asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        yield
        engine.dispose()

    # The docs pages' scripts come from the app itself (interpretrt.api_docs), never a CDN.
    app = offline_docs_app(title="InterPReT session store", version="1", lifespan=lifespan,
                           description="Internal API: the gateway and the workers call it with "
                                       "the shared token header.",
                           docs_url="/docs", redoc_url="/redoc", assets_url="/docs-assets")
    app.state.settings = settings
    app.state.db = Database.open(engine)
    install_error_handlers(app)
    guarded = [Depends(require_token)]
    app.include_router(service.health_router)
    app.include_router(service.router)
    for module in (participants, protocol, teaching, results, jobs):
        app.include_router(module.router, dependencies=guarded)
    return app
