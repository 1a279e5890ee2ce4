"""`create_app(settings)`: the gateway's FastAPI application, assembled.

Routes live in `interpretrt.gateway.routes.*`, one module per part of the participant's loop; this
module wires them together with the error shape, the body-size cap, the OpenAPI documents and
the connections opened at start-up.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from contextlib import asynccontextmanager

from fastapi import FastAPI

from interpretrt.api_docs import offline_docs_app
from interpretrt.gateway.body_limit import BodyLimitMiddleware
from interpretrt.gateway.errors import install_error_handlers
from interpretrt.gateway.routes import (
    demonstrations,
    drive,
    experimenter,
    health,
    instructions,
    jobs,
    participant,
    participant_detail,
    policy,
    protocol,
    study_admin,
    study_analysis,
    study_exports,
)
from interpretrt.gateway.settings import GatewaySettings
from interpretrt.gateway.state import GatewayState
from interpretrt.gateway.web import mount_web

API_PREFIX = "/api/v1"

_DESCRIPTION = """\
The public API of InterPReT: an experimenter creates studies and participants; each participant
joins with a join code, then instructs, demonstrates, trains and tests their own agent.

Authentication: `Authorization: Bearer <secret>`. The experimenter's secret is the deployment's
key; a participant's is the token `POST /api/v1/join` returns. Every error has the shape
`{"error": {"code": ..., "message": ..., "details": ...}}`.

Live driving is the WebSocket `/api/v1/drive` (token as a bearer header or `?token=`), which
carries the simulator's live-driving protocol and stores each finished demonstration.
"""

_TAGS = [
    {"name": "experimenter", "description": "Studies, participants, true deletion (logged)."},
    {"name": "participant", "description": "Join with a join code; who am I."},
    {"name": "protocol", "description": "The study's stages: consent, surveys, practice, "
                                        "debrief, withdrawal."},
    {"name": "instructions", "description": "The InterPReT condition's instructions."},
    {"name": "demonstrations", "description": "Upload, list, move; live driving at /drive."},
    {"name": "training", "description": "Train-and-test jobs and their progress."},
    {"name": "policy", "description": "Strategy, rollouts, history, submission."},
    {"name": "health", "description": "Liveness for the launcher and compose."},
]


def create_app(settings: GatewaySettings | None = None) -> FastAPI:
    settings = settings or GatewaySettings()

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        state = GatewayState.open(settings)
        app.state.gateway = state
        try:
            yield
        finally:
            await state.close()

    # The docs pages' scripts come from the app itself (interpretrt.api_docs), never a CDN.
    app = offline_docs_app(
        title="InterPReT gateway", version="0.1.0", description=_DESCRIPTION,
        openapi_tags=_TAGS, lifespan=lifespan, openapi_url=f"{API_PREFIX}/openapi.json",
        docs_url=f"{API_PREFIX}/docs", redoc_url=f"{API_PREFIX}/redoc",
        assets_url=f"{API_PREFIX}/docs-assets",
        swagger_ui_oauth2_redirect_url=f"{API_PREFIX}/docs/oauth2-redirect",
    )
    app.add_middleware(BodyLimitMiddleware, max_bytes=settings.max_body_bytes)
    install_error_handlers(app)  # after the other middleware: its crash guard goes outermost
    app.include_router(health.router)
    for module in (experimenter, study_admin, study_exports, study_analysis, participant_detail,
                   participant, protocol, instructions, demonstrations, jobs, policy, drive):
        app.include_router(module.router, prefix=API_PREFIX)
    mount_web(app)  # the participant and experimenter pages, on the same origin as the API
    return app
