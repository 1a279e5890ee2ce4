"""The unstructured baselines: the paper's MLP and the LLM-feature-layer MLP.

* `MLPPolicy`: flattened observation -> 80 hidden (ReLU) -> 3, randomly initialised from a seed.
  `inputs="paper58"` (the default) feeds the 56 tile values plus speed and heading, the paper's
  58 x 80 + 80 x 3; `inputs="all63"` feeds every observation value.
* `FeatureMLPPolicy`: the paper's third variant ("feature-engineered MLP"). The LLM writes only a
  feature layer, a class `RacecarFeatures(nn.Module)` mapping `(tiles, indicators) -> (B, F)`;
  an MLP `F -> 80 -> 3` on top of it learns the control. The feature layer is structure code and
  so is loaded only inside a sandbox child.

In eval mode (every rollout and evaluation: `runtime.as_batch_policy` sets it) the MLP layers take
one row at a time, so an observation gives the same action, to the last bit, alone or in a batch
of any size (docs/evaluation.md: a run is the same alone and batched). A batched matrix product
blocks its sums by the batch's shape: measured here, rows of a batch of 2-200 differed from the
same rows alone by up to 1.2e-7. Training (train mode) keeps the batched product: it needs speed
and the same batch shape every step, not invariance.
"""

from __future__ import annotations

import torch
from torch import nn

from interpretrt.carracing.spaces import N_ACTIONS
from interpretrt.policy.runtime import call_module

MLP_INPUTS = {"paper58": 58, "all63": 63}
HIDDEN = 80


def _seeded_mlp(n_inputs: int, hidden: int, seed: int) -> nn.Sequential:
    # A private generator state: building a model never disturbs the caller's global RNG.
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return nn.Sequential(nn.Linear(n_inputs, hidden), nn.ReLU(), nn.Linear(hidden, N_ACTIONS))


def rowwise(net: nn.Sequential, flat: torch.Tensor) -> torch.Tensor:
    """`net` on each row of `flat` (B, n) as a batch of one: the same numbers whatever B is.

    The layers are called as functions (no module call per row: that costs three times as much);
    a batch of one takes this same path, so alone and batched agree bit for bit.
    """
    layers = list(net)

    def one(row: torch.Tensor) -> torch.Tensor:
        for layer in layers:
            if isinstance(layer, nn.Linear):
                row = nn.functional.linear(row, layer.weight, layer.bias)
            elif isinstance(layer, nn.ReLU):
                row = torch.relu(row)
            else:
                row = layer(row)
        return row

    return torch.cat([one(row) for row in flat.split(1)])


def flatten_observation(tiles: torch.Tensor, indicators: torch.Tensor, inputs: str) -> torch.Tensor:
    """(B, 8, 7), (B, 7) -> (B, 58) or (B, 63) as `inputs` says."""
    flat_tiles = tiles.reshape(tiles.shape[0], -1)
    extra = indicators[:, :2] if inputs == "paper58" else indicators
    return torch.cat([flat_tiles, extra], dim=1)


class MLPPolicy(nn.Module):
    """The baseline: an MLP on the flattened observation."""

    def __init__(self, inputs: str = "paper58", hidden: int = HIDDEN, seed: int = 0) -> None:
        super().__init__()
        if inputs not in MLP_INPUTS:
            raise ValueError(f"inputs must be one of {sorted(MLP_INPUTS)}, not {inputs!r}")
        self.inputs = inputs
        self.net = _seeded_mlp(MLP_INPUTS[inputs], hidden, seed)

    def forward(self, tiles: torch.Tensor, indicators: torch.Tensor) -> torch.Tensor:
        flat = flatten_observation(tiles, indicators, self.inputs)
        return self.net(flat) if self.training else rowwise(self.net, flat)

    # Training's fast path (see `training.fit`): flatten the whole dataset once, then each batch
    # is one gather and the two layers; the same values as `forward` on the gathered rows.
    def prepare_inputs(self, tiles: torch.Tensor, indicators: torch.Tensor
                       ) -> tuple[torch.Tensor, ...]:
        return (flatten_observation(tiles, indicators, self.inputs),)

    def forward_prepared(self, flat: torch.Tensor) -> torch.Tensor:
        actions: torch.Tensor = self.net(flat)
        return actions


class FeatureMLPPolicy(nn.Module):
    """An LLM-written feature layer (`RacecarFeatures`) followed by an MLP F -> 80 -> 3."""

    def __init__(self, features: nn.Module, n_features: int, feature_mode: str = "batched",
                 hidden: int = HIDDEN, seed: int = 0) -> None:
        super().__init__()
        self.features = features
        self.feature_mode = feature_mode
        self.n_features = n_features
        self.head = _seeded_mlp(n_features, hidden, seed)

    def forward(self, tiles: torch.Tensor, indicators: torch.Tensor) -> torch.Tensor:
        features = call_module(self.features, self.feature_mode, tiles, indicators)
        flat = features.reshape(features.shape[0], -1)
        return self.head(flat) if self.training else rowwise(self.head, flat)
