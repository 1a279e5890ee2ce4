"""Policy artefacts: one safetensors file, metadata intact, malformed files refused."""

from __future__ import annotations

import json
import struct

import pytest
import torch

from interpretrt.policy.artifact import PolicyArtifact, load_artifact, save_artifact
from interpretrt.policy.errors import ArtifactError
from interpretrt.policy.loading import load_batch_policy, model_from_artifact
from interpretrt.policy.models import MLPPolicy
from interpretrt.policy.runtime import as_batch_policy
from tests.policy.data import synthetic_arrays


def _mlp_artifact() -> PolicyArtifact:
    model = MLPPolicy(seed=3)
    return PolicyArtifact(kind="mlp", weights=dict(model.state_dict()),
                          config={"lr": 0.001}, loss_curve=[0.5, 0.25],
                          options={"mlp_inputs": "paper58", "hidden": "80"})


def test_round_trip(tmp_path) -> None:
    original = _mlp_artifact()
    path = tmp_path / "policy.safetensors"
    data = save_artifact(original, path)
    assert path.read_bytes() == data
    (length,) = struct.unpack("<Q", data[:8])
    header = json.loads(data[8 : 8 + length])
    assert header["__metadata__"]["kind"] == "mlp"  # plain JSON header: no pickle anywhere
    loaded = load_artifact(path)
    assert loaded.loss_curve == [0.5, 0.25] and loaded.config == {"lr": 0.001}
    for name, tensor in original.weights.items():
        assert torch.equal(loaded.weights[name], tensor)


def test_mlp_policy_loads_in_the_host_and_acts_the_same() -> None:
    artifact = _mlp_artifact()
    tiles, indicators, _ = synthetic_arrays(n=4)
    direct = as_batch_policy(MLPPolicy(seed=3))(tiles, indicators)
    loaded = load_batch_policy(save_artifact(artifact))(tiles, indicators)
    assert (direct == loaded).all()


def test_the_mlp_acts_the_same_alone_and_in_a_batch_of_any_size() -> None:
    # a batched matrix product sums in an order that depends on the batch's shape (rows differed
    # by up to 1.2e-7): evaluation takes each row as a batch of one, bit-identical alone
    policy = load_batch_policy(save_artifact(_mlp_artifact()))
    tiles, indicators, _ = synthetic_arrays(n=200)
    alone = [policy(tiles[row], indicators[row]) for row in range(200)]
    for size in (2, 7, 64, 200):
        batched = policy(tiles[:size], indicators[:size])
        for row in range(size):
            assert (batched[row] == alone[row]).all(), (size, row)
    # training keeps the batched product (train mode): the same numbers up to rounding
    model = MLPPolicy(seed=3)
    t, i = torch.from_numpy(tiles), torch.from_numpy(indicators)
    with torch.no_grad():
        train_out = model(t, i)
        model.eval()
        torch.testing.assert_close(model(t, i), train_out, rtol=0, atol=1e-6)


@pytest.mark.parametrize("data", [b"", b"\x00" * 4, struct.pack("<Q", 10**9) + b"{}",
                                  struct.pack("<Q", 2) + b"{}",
                                  struct.pack("<Q", 5) + b"nope!"])
def test_malformed_files_are_refused(data: bytes) -> None:
    with pytest.raises(ArtifactError):
        load_artifact(data)


def test_a_foreign_safetensors_file_is_refused() -> None:
    from safetensors.torch import save

    with pytest.raises(ArtifactError, match="not an InterPReT policy"):
        load_artifact(save({"w": torch.zeros(2)}))


def test_weights_that_do_not_fit_are_refused() -> None:
    artifact = _mlp_artifact()
    artifact.weights["net.0.weight"] = torch.zeros(80, 63)
    with pytest.raises(ArtifactError, match="shape"):
        model_from_artifact(load_artifact(save_artifact(artifact)))


def test_kind_and_code_are_checked() -> None:
    with pytest.raises(ArtifactError, match="kind"):
        PolicyArtifact(kind="pickle", weights={})
    with pytest.raises(ArtifactError, match="code"):
        PolicyArtifact(kind="structured", weights={})
