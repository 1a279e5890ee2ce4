"""`python -m interpretrt.store`: migrate the database to head, then serve the API with uvicorn.

Start-up waits for the database (a container may come up before PostgreSQL accepts connections)
and refuses to serve a schema it could not migrate. A configuration it refuses (the development
token outside development, a bad number) ends it with exit code 2 and one line per variable.
"""

from __future__ import annotations

import logging
import time

import uvicorn
from sqlalchemy import text
from sqlalchemy.exc import OperationalError

from interpretrt.settings_check import refusal_exits, warn_unknown_variables
from interpretrt.store.app import create_app
from interpretrt.store.database import make_engine
from interpretrt.store.migrate import upgrade
from interpretrt.store.settings import StoreSettings

log = logging.getLogger("interpretrt.store")


def wait_for_database(url: str, timeout_s: float = 60.0) -> None:
    engine = make_engine(url)
    deadline = time.monotonic() + timeout_s
    try:
        while True:
            try:
                with engine.connect() as connection:
                    connection.execute(text("SELECT 1"))
                return
            except OperationalError as exc:
                if time.monotonic() > deadline:
                    raise SystemExit(f"the store's database is unreachable: {exc}") from exc
                log.warning("database not ready yet, retrying: %s", exc)
                time.sleep(1.0)
    finally:
        engine.dispose()


def main() -> None:
    with refusal_exits():
        settings = StoreSettings()
    logging.basicConfig(level=settings.log_level.upper())
    warn_unknown_variables()
    wait_for_database(settings.database_url)
    upgrade(settings.database_url)
    # Several workers: each process builds its own app (and engine) from the same environment.
    several = settings.workers > 1
    uvicorn.run("interpretrt.store.app:create_app" if several else create_app(settings),
                factory=several, workers=settings.workers if several else None,
                host=settings.host, port=settings.port, log_level=settings.log_level,
                access_log=settings.access_log)


if __name__ == "__main__":
    main()
