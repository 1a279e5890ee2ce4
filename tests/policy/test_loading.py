"""A policy back from its file (`policy.loading`), and `train_in_process`, the path the fork
server's warm-up takes (it swallows every error, so a break there would only show as slow
children)."""

from __future__ import annotations

import numpy as np

from interpretrt.policy.artifact import load_artifact
from interpretrt.policy.loading import load_batch_policy, model_from_artifact
from interpretrt.policy.models import MLPPolicy
from interpretrt.policy.training import BCConfig, train_in_process


def test_an_mlp_trained_in_process_loads_back_and_acts_in_the_box() -> None:
    rng = np.random.default_rng(0)
    arrays = (rng.uniform(-1, 1, (16, 8, 7)).astype(np.float32),
              rng.uniform(-1, 1, (16, 7)).astype(np.float32),
              np.tile(np.array([0.5, 1.0, 0.0], np.float32), (16, 1)))
    data = train_in_process("mlp", arrays, BCConfig(n_batches=3, batch_size=8))
    artifact = load_artifact(data)
    assert artifact.kind == "mlp" and len(artifact.loss_curve) == 3
    assert isinstance(model_from_artifact(artifact), MLPPolicy)
    actions = load_batch_policy(data)(arrays[0], arrays[1])
    assert actions.shape == (16, 3) and actions.dtype == np.float32
    assert (actions >= [-1, 0, 0]).all() and (actions <= [1, 1, 1]).all()
