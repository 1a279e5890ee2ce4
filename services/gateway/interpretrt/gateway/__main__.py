"""`python -m interpretrt.gateway`: serve the public API with uvicorn on the configured address.

A configuration the gateway refuses (the development key outside development, a bad number)
ends the process with exit code 2 and one line per variable, not a traceback; an `INTERPRET_*`
variable that no part reads (a misspelling) is logged with the name it most resembles.
"""

from __future__ import annotations

import uvicorn

from interpretrt.gateway import log_redaction
from interpretrt.gateway.app import create_app
from interpretrt.gateway.settings import GatewaySettings
from interpretrt.settings_check import refusal_exits, warn_unknown_variables


def main() -> None:
    with refusal_exits():
        settings = GatewaySettings()
    warn_unknown_variables()
    config = uvicorn.Config(create_app(settings), host=settings.host, port=settings.port,
                            log_level=settings.log_level, access_log=settings.access_log)
    # After uvicorn configured its loggers, so the filters stay on them.
    log_redaction.install()
    uvicorn.Server(config).run()


if __name__ == "__main__":
    main()
