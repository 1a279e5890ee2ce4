"""`offline_docs_app(...)`: a FastAPI app whose API docs pages load nothing from another host.

FastAPI's default `/docs` (Swagger UI) and `/redoc` load their scripts and styles from a CDN, so
in a lab without internet the pages are blank. fastapi-offline ships Swagger UI's and ReDoc's
files in its wheel and serves them from the app under `assets_url`; the gateway, the store and the
simulator all make their app here, so their docs pages are set up alike.
"""

from __future__ import annotations

from typing import Any

from fastapi import FastAPI, Request
from fastapi.openapi.docs import get_redoc_html
from fastapi.responses import HTMLResponse
from fastapi_offline import FastAPIOffline

#: Swagger UI would otherwise send the OpenAPI document to swagger.io's online validator (a badge
#: at the page's foot): a request to another host, and our internal API described to it.
SWAGGER_UI_PARAMETERS: dict[str, Any] = {"validatorUrl": None}
#: ReDoc's sidebar always loads the Redocly logo from Redocly's CDN (it hides it when that fails):
#: the browser is told to load images from the app alone, so no page view reaches that host.
REDOC_CSP = "img-src 'self' data:"


def offline_docs_app(*, docs_url: str, redoc_url: str, assets_url: str,
                     **fastapi_options: Any) -> FastAPI:
    """A FastAPI app (`fastapi_options` as for `FastAPI(...)`) with Swagger UI at `docs_url` and
    ReDoc at `redoc_url`, their files served by the app itself under `assets_url`."""
    app: FastAPI = FastAPIOffline(docs_url=docs_url, redoc_url=None, static_url=assets_url,
                                  swagger_ui_parameters=SWAGGER_UI_PARAMETERS, **fastapi_options)
    openapi_url = app.openapi_url

    @app.get(redoc_url, include_in_schema=False)
    async def redoc(request: Request) -> HTMLResponse:
        root = request.scope.get("root_path", "")
        page = get_redoc_html(openapi_url=f"{root}{openapi_url}", title=f"{app.title} - ReDoc",
                              redoc_js_url=f"{root}{assets_url}/redoc.standalone.js",
                              redoc_favicon_url=f"{root}{assets_url}/favicon.png",
                              with_google_fonts=False)
        page.headers["Content-Security-Policy"] = REDOC_CSP
        return page

    return app
