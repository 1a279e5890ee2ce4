"""The job system: one Celery app on Redis, the dispatch API, the reconciler.

The store is the source of truth: a job is a row there before it is a message in Redis, and a
worker claims the row before doing any work, so a redelivered or re-sent message never duplicates
a result. Modules:

- `settings`: `JobsSettings` (`INTERPRET_JOBS_*`).
- `queues`: the queue and task names, and which stage runs on which queue.
- `app`: `make_celery(settings)` and the process-wide `celery_app` the workers run.
- `events`: progress reports, published on a Redis pub/sub channel per job and kept in the store.
- `event_stream`: the models of those reports and of the gateway's SSE frames (`ProgressEvent`,
  `JobView`, `parse_frame`), and the chain's steps as a client places events with them.
- `stages`: `run_stage(...)`, the claim / heartbeat / complete-or-fail frame of every task, and
  `StageRun`, the job as its stage code sees it.
- `dispatch`: `submit_train_and_test(...)`, `submit_evaluation(...)`: what the gateway calls.
- `chain`: the train-and-test chain's plan, and moving a chain on to its next step.
- `context`: `JobContext`, what a process needs to send and run jobs (store, Celery, publisher).
- `store_client`, `store_retry`: the workers' store client, and which of its calls it repeats
  while the store does not answer.
- `broker_inspection`: which jobs have a message waiting in (or held unacknowledged by) Redis.
- `reconciler`, `sweep`: finds jobs whose worker died or whose message was lost, and sends them
  again (once, not every pass).
- `healthcheck`: a worker container's check that it reaches Redis and the store.

This package imports neither torch nor the simulator: the gateway imports it to submit work.
"""
