"""Alembic migrations of the store's schema (run them with `interpretrt.store.migrate`)."""
