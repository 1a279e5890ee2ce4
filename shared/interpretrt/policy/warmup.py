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
        "interpretrt.policy.loading",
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
    """One tiny MLP training run through the wire format, artefact round trip and act."""
    import numpy as np
    import numpy.ctypeslib  # noqa: F401 - numpy imports it lazily on some array paths

    from interpretrt.policy.loading import load_batch_policy
    from interpretrt.policy.training import BCConfig, train_in_process

    arrays = (np.zeros((4, 8, 7), np.float32), np.zeros((4, 7), np.float32),
              np.zeros((4, 3), np.float32))
    policy = load_batch_policy(train_in_process("mlp", arrays, BCConfig(n_batches=2,
                                                                        batch_size=4)))
    policy(arrays[0], arrays[1])


def _exercise_compiled_step() -> None:
    """Record a small structure-like step, batched and under vmap (paths that import lazily)."""
    import torch
    from torch import nn

    from interpretrt.policy.compiled_step import compile_step

    class Sample(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.w = nn.Parameter(torch.tensor(0.5))
            self.v = nn.Parameter(torch.tensor(0.3))

        def forward(self, tiles: torch.Tensor, indicators: torch.Tensor) -> torch.Tensor:
            weight = torch.softmax(-torch.abs(tiles[..., 5] - self.v), dim=-1)
            steer = torch.clamp(self.w * (weight * tiles[..., 0]).sum(dim=-1), -1.0, 1.0)
            gas = torch.relu(torch.minimum(self.v - indicators[..., 0], self.w))
            return torch.stack([steer, gas, torch.where(gas > 0, 0.0 * gas, gas)], dim=-1)

    class Unbatched(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.core = Sample()

        def forward(self, tiles: torch.Tensor, indicators: torch.Tensor) -> torch.Tensor:
            actions: torch.Tensor = torch.func.vmap(self.core)(tiles, indicators)
            return actions

    tiles, indicators, actions = torch.rand(4, 8, 7), torch.rand(4, 7), torch.rand(4, 3)
    for model in (Sample(), Unbatched()):
        compile_step(model, list(model.parameters()), [((tiles, indicators), actions)])


for _step in (_exercise, _import_environment, _exercise_policy_paths, _exercise_compiled_step):
    # A missing piece only makes children slower; an exception would stop the fork server.
    with contextlib.suppress(Exception):
        _step()
