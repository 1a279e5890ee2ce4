"""The session store: the source of truth of the InterPReT service.

It keeps studies, participants, their agents, instructions, demonstrations, policies, rollouts,
evaluation results, the performance history and the jobs the workers run. Redis only carries
work; anything that must survive a restart lives here.

This package is the server side only (SQLAlchemy, FastAPI, Alembic). What callers share with it,
the API's models, its errors and the clients, lives in `interpretrt.store_api` in shared/:

- `interpretrt.store.app.create_app()`: the FastAPI application.
- `python -m interpretrt.store`: run the migrations, then serve with uvicorn.
"""
