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
                                      extra="ignore",
                                      hide_input_in_errors=True)

    #: The Celery broker and the progress pub/sub (one Redis; db number picks the namespace).
    redis_url: str = "redis://127.0.0.1:6379/0"
    #: Prepended to every Redis key and pub/sub channel the job system uses, so that several
    #: deployments (or test runs) can share one Redis server and database.
    key_prefix: str = "interpret:"
    #: Seconds a delivered, unacknowledged message stays invisible before Redis hands it to
    #: another worker. It must exceed the longest job, or a slow job is delivered twice.
    visibility_timeout_s: float = Field(7200.0, gt=0)
    #: Seconds a claim stays live without a report from its worker: the bound for a claim
    #: without heartbeats. A worker's heartbeats and progress reports renew it; a job whose
    #: lease ran out is presumed dead and re-sent by the reconciler.
    lease_s: float = Field(120.0, gt=0)
    #: Seconds between two heartbeats of a running job's worker; 0: no heartbeat window, the
    #: lease alone notices a dead worker (renewed every third of it).
    heartbeat_interval_s: float = Field(2.0, ge=0)
    #: Missed heartbeats after which the worker is presumed dead and its job sent again (the
    #: window the claim asks the store for is this many intervals).
    heartbeat_misses: int = Field(3, ge=2)
    #: Seconds a worker waits before it tries a store call again that the store did not answer
    #: (a refused connection, 502/503/504), for the calls that are safe to repeat; each later
    #: wait is twice as long.
    store_retry_first_s: float = Field(0.2, gt=0)
    #: The longest wait between two tries of a store call.
    store_retry_max_s: float = Field(5.0, gt=0)
    #: Seconds a worker keeps trying one store call before it gives up (0: no retries).
    store_retry_total_s: float = Field(60.0, ge=0)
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
    #: Wall-clock seconds the fine-tuning of InterPReT+ (a study protocol's `finetune`) may add
    #: to a structure's training: what a participant waits on top of it.
    finetune_budget_s: float = Field(40.0, gt=0.0, le=600.0)
    #: Noisy drives of the fine-tuning's noise guard (policy/finetune.py): a faster candidate is
    #: kept only if it is not worse than the trained values with shaky controls either, so
    #: InterPReT+ never hands back an agent more fragile than the one the person taught (#13).
    #: It adds 12-16 s after the search on this kind of machine (docs/benchmarks.md); 0: no guard.
    finetune_guard_drives: int = Field(8, ge=0, le=64)
    #: A starting worker warms what its jobs need before it reports ready (the sandbox's fork
    #: server; on the restructure queue also the sentence encoder), so the first participant's
    #: job does not wait 10-15 s for it; false: the first job that needs them loads them. The
    #: tests turn it off, since most of their workers run a job or two, or are killed before one.
    warm_up_on_start: bool = True

    @model_validator(mode="after")
    def _visibility_must_outlast_lease(self) -> JobsSettings:
        if self.visibility_timeout_s <= self.lease_s:
            raise ValueError(
                f"INTERPRET_JOBS_VISIBILITY_TIMEOUT_S ({self.visibility_timeout_s}) must be longer "
                f"than INTERPRET_JOBS_LEASE_S ({self.lease_s}): otherwise Redis redelivers a job "
                "that is still running"
            )
        return self

    @property
    def heartbeat_window_s(self) -> float | None:
        """Seconds without a heartbeat after which a claim is lost (None: heartbeats off)."""
        if self.heartbeat_interval_s <= 0:
            return None
        return self.heartbeat_interval_s * self.heartbeat_misses
