"""The gateway's long-lived connections, opened at start-up and closed at shutdown.

One `GatewayState` per application: the settings, the async store client the routes use, an
httpx client for the simulator, an asyncio Redis client for job progress, and the job system's
context (sync: the dispatch API is called from a worker thread).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import httpx
import redis.asyncio as aioredis
from fastapi import Request

from interpretrt.gateway.driving_now import DrivingNow
from interpretrt.gateway.history_view import TrialNotes
from interpretrt.gateway.limits import InFlight, UploadLocks
from interpretrt.gateway.settings import GatewaySettings
from interpretrt.gateway.strategy_text import StrategyText
from interpretrt.gateway.token_cache import TokenCache
from interpretrt.jobs.context import JobContext
from interpretrt.jobs.settings import JobsSettings
from interpretrt.store_api.client import AsyncStoreClient, StoreClient, StoreClientSettings


@dataclass
class GatewayState:
    settings: GatewaySettings
    jobs_settings: JobsSettings
    store: AsyncStoreClient
    simulator: httpx.AsyncClient
    redis: aioredis.Redis
    jobs: JobContext
    #: Where the store is and its token: `INTERPRET_STORE_*`, as for every part.
    store_settings: StoreClientSettings = field(default_factory=StoreClientSettings)
    tokens: TokenCache = field(default_factory=lambda: TokenCache(0.0))
    #: Strategy summaries by policy id (a stored policy never changes, so neither does its text).
    strategies: dict[int, StrategyText] = field(default_factory=dict)
    #: What the trainer wrote in each policy of a history (`history_view`), for the same reason.
    trial_notes: TrialNotes = field(default_factory=TrialNotes)
    #: Per-participant limits (`interpretrt.gateway.limits`).
    test_drives: InFlight = field(default_factory=lambda: InFlight(1, "", "", ""))
    live_drives: InFlight = field(default_factory=lambda: InFlight(1, "", "", ""))
    upload_locks: UploadLocks = field(default_factory=UploadLocks)
    #: The socket each participant is driving on: one live drive at a time.
    driving_now: DrivingNow = field(default_factory=DrivingNow)

    @classmethod
    def open(cls, settings: GatewaySettings) -> GatewayState:
        store_settings = StoreClientSettings()
        jobs_settings = JobsSettings()
        if settings.redis_url:
            jobs_settings.redis_url = settings.redis_url
        store = AsyncStoreClient.from_settings(store_settings,
                                               max_connections=settings.store_connections)
        # Rollouts of a 1000-step episode take a few seconds; the read timeout leaves room.
        simulator = httpx.AsyncClient(base_url=settings.simulator_url,
                                      timeout=httpx.Timeout(10.0, read=120.0))
        redis = aioredis.Redis.from_url(jobs_settings.redis_url)
        jobs = JobContext.create(jobs_settings,
                                 store=StoreClient.from_settings(store_settings))
        test_drives = InFlight(settings.max_concurrent_test_drives, "test_drive_running",
                               "test drive", "wait for it to finish, then start the next one")
        live_drives = InFlight(settings.max_live_drives, "drive_open", "live drive",
                               "stop one (or close its tab) before opening another")
        return cls(settings, jobs_settings, store, simulator, redis, jobs,
                   store_settings=store_settings,
                   tokens=TokenCache(settings.auth_cache_seconds), test_drives=test_drives,
                   live_drives=live_drives)

    def remember_strategy(self, policy_id: int, strategy: StrategyText) -> None:
        if len(self.strategies) >= 4096:
            self.strategies.pop(next(iter(self.strategies)))
        self.strategies[policy_id] = strategy

    async def close(self) -> None:
        await self.store.aclose()
        await self.simulator.aclose()
        await self.redis.aclose()
        self.jobs.close()


def get_state(request: Request) -> GatewayState:
    gateway: GatewayState = request.app.state.gateway
    return gateway
