"""A trained policy as one `.safetensors` file: weights plus string metadata. Never a pickle.

Metadata keys (all strings, JSON where structured): `format` (`interpret-policy/1`), `kind`
(`structured` | `mlp` | `feature_mlp`), `code` (structure code, empty for the MLP), `class_name`,
`call_mode` (`batched` | `vmap` | `loop`), `sections` (the four sections and provenance, JSON),
`config` (the training config, JSON), `loss_curve` (JSON list), `initial_params` and
`learned_params` (JSON name -> list), and model options (`mlp_inputs`, `hidden`, `n_features`).

Loading reads the header with our own small parser (`artifact_header`: 8-byte length, JSON) so a
malformed file gives an `ArtifactError` saying what is wrong; tensors come from
`safetensors.torch.load`. This module is the file format only; `loading` rebuilds the policy
module a file describes.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from safetensors.torch import load as load_tensors
from safetensors.torch import save as save_tensors

from interpretrt.policy.artifact_header import FORMAT, JSON_KEYS, read_metadata
from interpretrt.policy.errors import ArtifactError

KINDS = ("structured", "mlp", "feature_mlp")


@dataclass
class PolicyArtifact:
    """The contents of a policy file."""

    kind: str
    weights: dict[str, torch.Tensor]
    code: str = ""
    class_name: str = ""
    call_mode: str = "batched"
    sections: dict[str, Any] = field(default_factory=dict)
    config: dict[str, Any] = field(default_factory=dict)
    loss_curve: list[float] = field(default_factory=list)
    initial_params: dict[str, Any] = field(default_factory=dict)
    learned_params: dict[str, Any] = field(default_factory=dict)
    options: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ArtifactError(f"An artefact's kind must be one of {', '.join(KINDS)}, "
                                f"not {self.kind!r}.")
        if self.kind != "mlp" and not self.code.strip():
            raise ArtifactError(f"A {self.kind} artefact needs the structure code; it is empty.")


def save_artifact(artifact: PolicyArtifact, path: str | Path | None = None) -> bytes:
    """Serialise to safetensors bytes (and write them to `path` when given)."""
    metadata = {
        "format": FORMAT,
        "kind": artifact.kind,
        "code": artifact.code,
        "class_name": artifact.class_name,
        "call_mode": artifact.call_mode,
        **{key: json.dumps(getattr(artifact, key), sort_keys=True) for key in JSON_KEYS},
        **{f"option.{key}": str(value) for key, value in artifact.options.items()},
    }
    # safetensors refuses shared or non-contiguous storage; give it private, contiguous copies.
    weights = {name: tensor.detach().contiguous().clone()
               for name, tensor in artifact.weights.items()}
    data = save_tensors(weights, metadata=metadata)
    if path is not None:
        Path(path).write_bytes(data)
    return data


def load_artifact(source: bytes | str | Path) -> PolicyArtifact:
    """Read artefact bytes (or a path to them)."""
    data = Path(source).read_bytes() if isinstance(source, str | Path) else bytes(source)
    metadata = read_metadata(data)
    try:
        weights = load_tensors(data)
        parsed = {key: json.loads(metadata.get(key, "null") or "null") for key in JSON_KEYS}
    except Exception as exc:  # noqa: BLE001 - any decoding failure is one user-facing error
        raise ArtifactError(f"The policy file could not be read: {exc}.") from None
    options = {key[len("option."):]: value for key, value in metadata.items()
               if key.startswith("option.")}
    return PolicyArtifact(
        kind=metadata.get("kind", ""),
        weights=weights,
        code=metadata.get("code", ""),
        class_name=metadata.get("class_name", ""),
        call_mode=metadata.get("call_mode", "batched"),
        sections=parsed["sections"] or {},
        config=parsed["config"] or {},
        loss_curve=parsed["loss_curve"] or [],
        initial_params=parsed["initial_params"] or {},
        learned_params=parsed["learned_params"] or {},
        options=options,
    )
