"""The one Celery app of InterPReT, configured for at-least-once delivery on Redis.

Workers are started per queue (`interpret worker --queue train`, or
`celery -A interpretrt.jobs.app:celery_app worker -Q train`). The settings below are what makes a
job survive a dead worker or a lost message; the store's claim makes the repeat harmless:

- `acks_late`: a message is acknowledged after its task ran, not when it was received.
- `reject_on_worker_lost`: a pool process killed mid-task puts its message back on the queue.
- prefetch 1: a worker holds only the message it runs, so a busy worker does not sit on work an
  idle one could take.
- a visibility timeout longer than the longest job: Redis redelivers an unacknowledged message
  only after it, so a slow job is not handed to a second worker while it runs.
- no result backend: results live in the store, which the gateway reads.
"""

from __future__ import annotations

from celery import Celery

from interpretrt.jobs import queues
from interpretrt.jobs.settings import JobsSettings

#: The modules that define the tasks; imported by the worker, never by senders.
TASK_MODULES = ("interpretrt.restructurer.tasks", "interpretrt.trainer.tasks")


def make_celery(settings: JobsSettings | None = None) -> Celery:
    """A Celery app for the given settings (the environment's when None)."""
    settings = settings or JobsSettings()
    app = Celery("interpret", broker=settings.redis_url, include=list(TASK_MODULES))
    app.conf.update(
        task_acks_late=True,
        task_reject_on_worker_lost=True,
        task_acks_on_failure_or_timeout=True,
        worker_prefetch_multiplier=1,
        task_ignore_result=True,
        task_serializer="json",
        accept_content=["json"],
        task_default_queue=queues.TRAIN,
        task_routes={name: {"queue": queue} for queue, name in queues.TASK_FOR_QUEUE.items()},
        task_create_missing_queues=True,
        broker_connection_retry_on_startup=True,
        # A running task keeps going when Redis drops: its result goes to the store, and the
        # claim refuses the copy Redis may hand out again.
        worker_cancel_long_running_tasks_on_connection_loss=False,
        broker_transport_options={
            "visibility_timeout": settings.visibility_timeout_s,
            "global_keyprefix": settings.key_prefix,
        },
        worker_send_task_events=True,
        task_send_sent_event=True,
    )
    app.conf.interpret_settings = settings
    return app


celery_app = make_celery()


def consumed_queues(worker: object) -> set[str]:
    """The queues a starting worker (a `worker_ready` signal's sender) consumes from."""
    amqp = getattr(getattr(worker, "app", None), "amqp", None)
    return set(getattr(getattr(amqp, "queues", None), "consume_from", None) or ())


def queues_to_warm(worker: object) -> set[str]:
    """The queues whose work a starting worker should warm up for: those it consumes from, or
    none when the settings' `warm_up_on_start` is off."""
    settings = getattr(getattr(worker, "app", None), "conf", {}).get("interpret_settings")
    if settings is not None and not settings.warm_up_on_start:
        return set()
    return consumed_queues(worker)
