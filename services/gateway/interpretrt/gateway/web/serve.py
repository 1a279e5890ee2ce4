"""`python -m interpretrt.gateway.web.serve`: the gateway with the web pages mounted, on uvicorn.

Exactly `app = create_app(); mount_web(app)` with the gateway's own settings (address, port, log
level), for running and testing the pages before `create_app()` mounts them itself.
"""

from __future__ import annotations

import uvicorn

from interpretrt.gateway.app import create_app
from interpretrt.gateway.settings import GatewaySettings
from interpretrt.gateway.web.mount import mount_web


def main() -> None:
    settings = GatewaySettings()
    app = create_app(settings)
    if not any(getattr(route, "path", None) == "/static" for route in app.routes):
        mount_web(app)  # once `create_app()` mounts the pages itself this is a no-op
    uvicorn.run(app, host=settings.host, port=settings.port, log_level=settings.log_level)


if __name__ == "__main__":
    main()
