"""Imported by the sandbox's fork server only: torch, numpy and torch's lazy code paths, warm.

Importing this module imports torch and the policy runtime and runs one tiny forward, backward,
Adam step and `vmap` call, so that every module those paths import lazily is already loaded when a
child forks. Children cannot open new files (see `sandbox`), so a lazy import there would fail.
Nothing here may raise: an exception would stop the fork server.
"""

from __future__ import annotations

import contextlib


def _exercise() -> None:
    import numpy as np
    import torch
    from torch import nn

    layer = nn.Linear(4, 3)
    optimizer = torch.optim.Adam(layer.parameters(), lr=1e-3)
    inputs = torch.from_numpy(np.zeros((2, 4), dtype=np.float32))
    loss = torch.nn.functional.mse_loss(layer(inputs), torch.zeros(2, 3))
    loss.backward()
    optimizer.step()
    torch.func.vmap(lambda row: row * 2.0)(inputs)
    torch.stack([inputs.sum(dim=1), inputs.mean(dim=1)], dim=1).clamp(-1.0, 1.0)


def _import_environment() -> None:
    import importlib

    for name in (
        "interpretrt.policy.artifact",
        "interpretrt.policy.models",
        "interpretrt.policy.runtime",
        "interpretrt.policy.training",
        "interpretrt.policy.checks",
        "interpretrt.policy.summary",
        "gymnasium.envs.box2d.car_racing",
        "interpretrt.carracing",
        "interpretrt.carracing.observation",
        "interpretrt.carracing.env",
        "interpretrt.carracing.rollout",
        "interpretrt.carracing.suite",
        "interpretrt.demonstration",
    ):
        try:
            importlib.import_module(name)
        except Exception:  # noqa: BLE001 - a part not built yet only makes children slower
            continue


def _exercise_policy_paths() -> None:
    """One tiny MLP training run, artefact round trip and act: the children's common path."""
    import pickle

    import numpy as np
    import numpy.ctypeslib  # noqa: F401 - numpy imports it lazily on some array paths

    from interpretrt.policy.artifact import load_artifact, model_from_artifact
    from interpretrt.policy.runtime import as_batch_policy
    from interpretrt.policy.training import BCConfig, _run

    arrays = (np.zeros((4, 8, 7), np.float32), np.zeros((4, 7), np.float32),
              np.zeros((4, 3), np.float32))
    pickle.loads(pickle.dumps(arrays))
    raw = _run("mlp", None, arrays, BCConfig(n_batches=2, batch_size=4).to_dict(), None, None)
    policy = as_batch_policy(model_from_artifact(load_artifact(raw["artifact"])))
    policy(arrays[0], arrays[1])


for _step in (_exercise, _import_environment, _exercise_policy_paths):
    # A missing piece only makes children slower; an exception would stop the fork server.
    with contextlib.suppress(Exception):
        _step()
