"""Alembic's environment for the store: the target metadata and how to connect.

A caller may hand over an open connection in `config.attributes["connection"]` (the tests do);
otherwise the URL comes from the Alembic config, or from the store's settings.
"""

from __future__ import annotations

from alembic import context
from sqlalchemy.engine import Connection

from interpretrt.store.database import is_sqlite, make_engine
from interpretrt.store.models import Base
from interpretrt.store.settings import StoreSettings

config = context.config
target_metadata = Base.metadata


def _url() -> str:
    return config.get_main_option("sqlalchemy.url") or StoreSettings().database_url


def _configure(connection: Connection, sqlite: bool) -> None:
    # Batch mode lets later migrations alter SQLite tables (copy-and-move).
    context.configure(connection=connection, target_metadata=target_metadata,
                      render_as_batch=sqlite, compare_type=True)


def run_migrations_offline() -> None:
    context.configure(url=_url(), target_metadata=target_metadata, literal_binds=True,
                      render_as_batch=is_sqlite(_url()))
    with context.begin_transaction():
        context.run_migrations()


def run_migrations_online() -> None:
    connection = config.attributes.get("connection")
    if connection is not None:
        _configure(connection, connection.dialect.name == "sqlite")
        with context.begin_transaction():
            context.run_migrations()
        return
    engine = make_engine(_url())
    try:
        with engine.connect() as connection:
            _configure(connection, connection.dialect.name == "sqlite")
            with context.begin_transaction():
                context.run_migrations()
    finally:
        engine.dispose()


if context.is_offline_mode():
    run_migrations_offline()
else:
    run_migrations_online()
