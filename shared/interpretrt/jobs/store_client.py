"""`JobStoreClient`: the store client of the job system, with a claim that asks for a heartbeat
window and, in workers, store calls retried with backoff while the store does not answer.

Which calls are repeated, and why that is safe, is `store_retry`'s business; this class only
runs the loop around each call.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import TypeVar
from urllib.parse import quote

import httpx

from interpretrt.jobs.settings import JobsSettings
from interpretrt.jobs.store_retry import Backoff, never_repeated, replay_reason, transient, unsent
from interpretrt.store_api import schemas as s
from interpretrt.store_api.client import Request, StoreClient, StoreClientSettings
from interpretrt.store_api.errors import Unavailable

log = logging.getLogger(__name__)
T = TypeVar("T")


def _job(response: httpx.Response) -> s.Job:
    return s.Job.model_validate_json(response.content)


class JobStoreClient(StoreClient):
    """A `StoreClient` for workers and the reconciler. With a `backoff`, each call that may be
    repeated (`store_retry`) is tried again while the store does not answer, up to the
    backoff's budget; then the last `Unavailable` is raised as before."""

    def __init__(self, base_url: str, token: str, *, backoff: Backoff | None = None,
                 timeout_s: float = 30.0, transport: httpx.BaseTransport | None = None,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        super().__init__(base_url, token, timeout_s=timeout_s, transport=transport)
        self.backoff = backoff
        self._sleep = sleep

    @classmethod
    def for_worker(cls, settings: JobsSettings,
                   store: StoreClientSettings | None = None) -> JobStoreClient:
        """The client of a worker process: the store every part is told of
        (`INTERPRET_STORE_URL` / `..._TOKEN`), with the job settings' backoff."""
        store = store or StoreClientSettings()
        return cls(store.url, store.token.get_secret_value(), timeout_s=store.timeout_s,
                   backoff=Backoff.from_settings(settings))

    def claim_job(self, job_id: str, worker: str,
                  heartbeat_s: float | None = None) -> s.Job:
        """Claim the job; with `heartbeat_s` the claim is lost after that many seconds without a
        progress report, even within its lease (the store's heartbeat window)."""
        params = {"heartbeat_s": heartbeat_s} if heartbeat_s is not None else None
        return self._send(Request("POST", f"/jobs/{quote(job_id, safe='')}/claim", _job,
                                  {"json": {"worker": worker}, "params": params}))

    def _send(self, request: Request[T]) -> T:
        method, path = request.method, request.path
        if self.backoff is None or never_repeated(method, path):
            return super()._send(request)
        reason = replay_reason(method, path, request.kwargs)
        waits = self.backoff.waits()
        while True:
            try:
                return super()._send(request)
            except Unavailable as exc:
                if not (unsent(exc) or (reason is not None and transient(exc))):
                    raise
                wait = next(waits, None)
                if wait is None:
                    log.warning("store call %s %s gave up after %.0f s: %s", method, path,
                                self.backoff.total_s, exc)
                    raise
                why = "never sent" if unsent(exc) else f"safe to repeat: {reason}"
                log.warning("store call %s %s failed (%s); retrying in %.1f s (%s)", method,
                            path, exc.message, wait, why)
                self._sleep(wait)
