"""The job system: one Celery app on Redis, the dispatch API, the reconciler.

The store is the source of truth: a job is a row there before it is a message in Redis, and a
worker claims the row before doing any work, so a redelivered or re-sent message never duplicates
a result. Modules:

- `settings`: `JobsSettings` (`INTERPRET_JOBS_*`).
- `queues`: the queue and task names, and which stage runs on which queue.
- `app`: `make_celery(settings)` and the process-wide `celery_app` the workers run.
- `events`: progress reports, published on a Redis pub/sub channel per job and kept in the store.
- `claiming`: `run_claimed(...)`, the claim / heartbeat / complete-or-fail frame of every task.
- `dispatch`: `submit_train_and_test(...)`, `submit_restructure(...)`, `submit_evaluation(...)`,
  `send_job(...)`: what the gateway calls.
- `broker_inspection`: which jobs have a message waiting in (or held unacknowledged by) Redis.
- `reconciler`: finds jobs whose worker died or whose message was lost, and sends them again.

This package imports neither torch nor the simulator: the gateway imports it to submit work.
"""
