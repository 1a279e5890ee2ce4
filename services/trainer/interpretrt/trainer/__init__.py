"""The training worker: the stage code the `train` and `evaluate` queues run.

- `training_stage`: behaviour cloning of the participant's structure (or the baseline MLP) on the
  demonstrations marked used; stores the policy.
- `testing_stage`: the nominal test drive of the new policy (sandboxed) and its history entry.
- `evaluation_stage`: the evaluation suite on a stored policy.
- `tasks`: the Celery tasks (`interpret.train`, `interpret.evaluate`) that run them inside
  `interpretrt.jobs.stages.run_stage`.
"""
