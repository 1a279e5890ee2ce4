"""A trained policy back from its file: the module an artefact describes, or its `BatchPolicy`.

`artifact` is the file format; this module puts the file together with the code that builds the
modules (`models` for the MLPs, `runtime` for structure code), so neither of those needs to know
the file. Structure kinds exec their code, which `runtime.load_structure` allows only inside a
sandbox child.
"""

from __future__ import annotations

import torch
from torch import nn

from interpretrt.policy.artifact import PolicyArtifact, load_artifact
from interpretrt.policy.errors import ArtifactError
from interpretrt.policy.models import HIDDEN, FeatureMLPPolicy, MLPPolicy
from interpretrt.policy.runtime import BatchPolicy, PolicyModel, as_batch_policy, load_structure
from interpretrt.policy.validation import FEATURES_CLASS, POLICY_CLASS


def model_from_artifact(artifact: PolicyArtifact, validate: bool = True) -> nn.Module:
    """Rebuild the trained (B, 8, 7), (B, 7) -> (B, 3) module; structure kinds need a sandbox."""
    model: nn.Module
    if artifact.kind == "mlp":
        model = MLPPolicy(inputs=artifact.options.get("mlp_inputs", "paper58"),
                          hidden=int(artifact.options.get("hidden", HIDDEN)))
    elif artifact.kind == "structured":
        core = load_structure(artifact.code, artifact.class_name or POLICY_CLASS, validate)
        model = PolicyModel(core, mode=artifact.call_mode)
    else:
        features = load_structure(artifact.code, artifact.class_name or FEATURES_CLASS, validate)
        model = FeatureMLPPolicy(features, int(artifact.options["n_features"]),
                                 feature_mode=artifact.call_mode,
                                 hidden=int(artifact.options.get("hidden", HIDDEN)))
    _load_weights(model, artifact.weights)
    return model


def _load_weights(model: nn.Module, weights: dict[str, torch.Tensor]) -> None:
    expected = dict(model.state_dict())
    missing = sorted(set(expected) - set(weights))
    extra = sorted(set(weights) - set(expected))
    if missing or extra:
        raise ArtifactError(
            f"The policy file's weights do not fit its code (missing: {missing or 'none'}; "
            f"unexpected: {extra or 'none'})."
        )
    for name, tensor in weights.items():
        if tensor.shape != expected[name].shape:
            raise ArtifactError(f"The weight {name!r} has shape {tuple(tensor.shape)}; the code "
                                f"builds {tuple(expected[name].shape)}.")
    model.load_state_dict(weights)


def load_batch_policy(artifact: bytes) -> BatchPolicy:
    """A `BatchPolicy` from artefact bytes; structure kinds only inside a sandbox process."""
    return as_batch_policy(model_from_artifact(load_artifact(artifact)))
