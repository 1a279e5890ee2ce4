"""The artefact header parser (`policy.artifact_header`): torch-free, and what it reads is what
the whole-file loader reads."""

from __future__ import annotations

import json
import struct
import subprocess
import sys

import pytest

from interpretrt.policy.artifact import PolicyArtifact, load_artifact, save_artifact
from interpretrt.policy.artifact_header import artifact_header
from interpretrt.policy.errors import ArtifactError
from interpretrt.policy.models import MLPPolicy


def test_the_header_says_what_the_loader_reads() -> None:
    model = MLPPolicy(seed=1)
    data = save_artifact(PolicyArtifact(
        kind="mlp", weights=dict(model.state_dict()), sections={"description": "d"},
        loss_curve=[1.0, 0.5], learned_params={"w": [1.0]}, options={"hidden": "80"}))
    header, loaded = artifact_header(data), load_artifact(data)
    assert header["kind"] == loaded.kind == "mlp"
    assert header["sections"] == loaded.sections and header["loss_curve"] == loaded.loss_curve
    assert header["learned_params"] == loaded.learned_params
    assert header["initial_params"] == {} and header["option.hidden"] == "80"


def _safetensors(metadata: dict[str, str]) -> bytes:
    body = json.dumps({"__metadata__": metadata}).encode()
    return struct.pack("<Q", len(body)) + body


@pytest.mark.parametrize("data", [
    b"short",
    struct.pack("<Q", 10**9) + b"{}",
    struct.pack("<Q", 4) + b"nope",
    _safetensors({"format": "someone-else/1"}),
    _safetensors({"format": "interpret-policy/1", "sections": "{not json"}),
])
def test_anything_else_is_refused_with_a_sentence(data: bytes) -> None:
    with pytest.raises(ArtifactError, match=r"^The policy file|^This safetensors file"):
        artifact_header(data)


def test_reading_a_header_imports_no_torch() -> None:
    probe = ("import sys, interpretrt.policy.artifact_header; "
             "print('torch' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "False"
