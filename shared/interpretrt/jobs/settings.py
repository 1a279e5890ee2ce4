"""The job system's configuration: one pydantic-settings class read from `INTERPRET_JOBS_*`.

Every process that touches jobs (the gateway when it submits, each worker, the reconciler) reads
the same class, so a deployment sets these once (see `deploy/.env.example`).
"""

from __future__ import annotations

from pydantic import Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict


class JobsSettings(BaseSettings):
    """Where the broker and the store are, and the timings that make delivery at-least-once."""

    model_config = SettingsConfigDict(env_prefix="INTERPRET_JOBS_", env_file=".env",
                                      extra="ignore")

    #: The Celery broker and the progress pub/sub (one Redis; db number picks the namespace).
    redis_url: str = "redis://127.0.0.1:6379/0"
    #: Prepended to every Redis key and pub/sub channel the job system uses, so that several
    #: deployments (or test runs) can share one Redis server and database.
    key_prefix: str = "interpret:"
    #: The session store's internal REST API and the token it expects.
    store_url: str = "http://127.0.0.1:8001"
    store_token: str = "dev-store-token"
    #: Seconds a delivered, unacknowledged message stays invisible before Redis hands it to
    #: another worker. It must exceed the longest job, or a slow job is delivered twice.
    visibility_timeout_s: float = Field(7200.0, gt=0)
    #: Seconds a claim stays live without a heartbeat. A worker renews it every third of it
    #: while the job runs; a job whose lease ran out is presumed dead and re-sent by the
    #: reconciler.
    lease_s: float = Field(120.0, gt=0)
    #: Seconds a job may sit `queued` in the store before the reconciler checks that its message
    #: is still in Redis (and re-sends it if not).
    queued_grace_s: float = Field(30.0, gt=0)
    #: Seconds between two reconciler passes.
    reconcile_interval_s: float = Field(10.0, gt=0)
    #: The reconciler touches this file after every pass; a container healthcheck reads its age.
    #: Empty: no file.
    heartbeat_file: str = ""
    #: Claims after which a job is failed instead of re-sent (a job that kills its worker every
    #: time must not loop forever).
    max_attempts: int = Field(5, ge=1)
    #: Behaviour-cloning batches per training job; None keeps the paper's 800. Tests and demos
    #: on a small machine lower it.
    train_batches: int | None = Field(None, ge=1)
    #: Train on the compiled step (bit-identical to autograd, checked on the first two batches,
    #: eager where it cannot be compiled); false: eager autograd throughout. A switch for the
    #: trainer workers, in case a structure ever trips it.
    compiled_step: bool = True
    #: Step limit of the nominal rollout after training (the metric's cutoff is 1000).
    rollout_max_steps: int = Field(1000, ge=1, le=1000)

    @model_validator(mode="after")
    def _visibility_must_outlast_lease(self) -> JobsSettings:
        if self.visibility_timeout_s <= self.lease_s:
            raise ValueError(
                f"INTERPRET_JOBS_VISIBILITY_TIMEOUT_S ({self.visibility_timeout_s}) must be longer "
                f"than INTERPRET_JOBS_LEASE_S ({self.lease_s}): otherwise Redis redelivers a job "
                "that is still running"
            )
        return self
