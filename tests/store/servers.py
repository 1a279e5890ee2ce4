"""A real store process for the tests: `python -m interpretrt.store` on a free port."""

from __future__ import annotations

from pathlib import Path

from tests.support.services import Service


class StoreServer(Service):
    """The store (migrations, then uvicorn), started on construction; `url` is where it
    listens. Its log is `log_path`'s folder and stem (`<folder>/<stem>.log`); this process's
    `INTERPRET_*` settings and `DATABASE_URL` never reach it."""

    def __init__(self, database_url: str, token: str, log_path: Path,
                 extra_env: dict[str, str] | None = None) -> None:
        super().__init__(log_path.stem, ["-m", "interpretrt.store"], {}, log_path.parent,
                         clean_env=True)
        self.env.pop("DATABASE_URL", None)
        self.env.update(INTERPRET_DATABASE_URL=database_url, INTERPRET_STORE_TOKEN=token,
                        INTERPRET_STORE_PORT=str(self.port), INTERPRET_STORE_LOG_LEVEL="warning")
        self.env.update(extra_env or {})
        self.start()
