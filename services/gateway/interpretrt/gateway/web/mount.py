"""`mount_web(app)`: the page routes and the `/static` files of the web interface.

Each page is one HTML file in `pages/`; `/watch` shares the driving page and `/questionnaire` the
background survey's (the script picks its mode from the path). Pages are sent with
`Cache-Control: no-cache` so a redeployed gateway never serves a stale page next to new scripts.
This module adds routes only: it holds no API logic.
"""

from __future__ import annotations

from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import FileResponse, RedirectResponse
from fastapi.staticfiles import StaticFiles

_HERE = Path(__file__).parent
PAGES_DIR = _HERE / "pages"
STATIC_DIR = _HERE / "static"

#: URL path → HTML file in `pages/`. The study protocol's stages each have a page (the scripts
#: send a participant to their stage's page); the two surveys share one.
PAGES: dict[str, str] = {
    "/": "join.html",
    "/consent": "consent.html",
    "/background": "survey.html",
    "/practice": "practice.html",
    "/home": "home.html",
    "/drive": "drive.html",
    "/watch": "drive.html",
    "/strategy": "strategy.html",
    "/questionnaire": "survey.html",
    "/debrief": "debrief.html",
    "/done": "closing.html",
    "/withdrawn": "withdrawn.html",
    "/experimenter": "experimenter.html",
}

_NO_CACHE = {"Cache-Control": "no-cache"}


def _page_route(app: FastAPI, path: str, filename: str) -> None:
    file = PAGES_DIR / filename
    if not file.is_file():
        raise FileNotFoundError(f"the web page {file} is missing from the gateway package")

    async def page() -> FileResponse:
        return FileResponse(file, media_type="text/html", headers=_NO_CACHE)

    page.__name__ = f"page_{filename.removesuffix('.html')}_{path.strip('/') or 'root'}"
    app.add_api_route(path, page, methods=["GET"], include_in_schema=False)


def mount_web(app: FastAPI) -> FastAPI:
    """Add the web pages and their static files to `app` (the gateway); returns `app`."""
    for path, filename in PAGES.items():
        _page_route(app, path, filename)

    async def join_alias() -> RedirectResponse:
        return RedirectResponse("/", status_code=307)

    app.add_api_route("/join", join_alias, methods=["GET"], include_in_schema=False)
    app.mount("/static", StaticFiles(directory=STATIC_DIR), name="web-static")
    return app
