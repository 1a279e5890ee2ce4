"""`python -m interpretrt.gateway`: serve the public API with uvicorn on the configured address.

A configuration the gateway refuses (the development key outside development, a bad number)
ends the process with exit code 2 and one line per problem, not a traceback.
"""

from __future__ import annotations

import sys

import uvicorn
from pydantic import ValidationError

from interpretrt.gateway import log_redaction
from interpretrt.gateway.app import create_app
from interpretrt.gateway.settings import GatewaySettings


def main() -> None:
    try:
        settings = GatewaySettings()
    except ValidationError as error:
        for problem in error.errors():
            where = ".".join(str(part) for part in problem["loc"])
            print(f"gateway configuration: {where + ': ' if where else ''}{problem['msg']}",
                  file=sys.stderr)
        raise SystemExit(2) from None
    config = uvicorn.Config(create_app(settings), host=settings.host, port=settings.port,
                            log_level=settings.log_level, access_log=settings.access_log)
    # After uvicorn configured its loggers, so the filters stay on them.
    log_redaction.install()
    uvicorn.Server(config).run()


if __name__ == "__main__":
    main()
