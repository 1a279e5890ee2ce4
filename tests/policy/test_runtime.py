"""The runtime: batched and one-sample code behind one call, clipping, and where it may run."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from interpretrt.policy.errors import SandboxError
from interpretrt.policy.sandbox import run_sandboxed
from tests.policy import tasks
from tests.policy.data import synthetic_arrays
from tests.policy.sample_code import LANE_KEEPER, UNBATCHED


@pytest.mark.parametrize(("code", "mode"), [(LANE_KEEPER, "batched"), (UNBATCHED, "vmap")])
def test_batched_and_unbatched_code_give_b_by_3(code: str, mode: str,
                                                warm_sandbox: float) -> None:
    tiles, indicators, _ = synthetic_arrays(n=6)
    result = run_sandboxed(tasks.call_structure, code, tiles, indicators, result=Any)
    assert result["mode"] == mode
    assert result["batched"].shape == (6, 3)
    np.testing.assert_allclose(result["batched"], np.stack(result["single"]), atol=1e-6)


def test_structure_code_never_loads_in_the_host() -> None:
    with pytest.raises(SandboxError, match="inside a sandbox"):
        tasks.load_structure_here(LANE_KEEPER)


def test_batch_policy_clips_into_the_action_box() -> None:
    import torch

    from interpretrt.policy.runtime import as_batch_policy

    class Wild(torch.nn.Module):
        def forward(self, tiles: torch.Tensor, indicators: torch.Tensor) -> torch.Tensor:
            return torch.tensor([[5.0, -2.0, 3.0], [-5.0, 0.5, float("nan")]])

    policy = as_batch_policy(Wild())
    actions = policy(np.zeros((2, 8, 7), np.float32), np.zeros((2, 7), np.float32))
    assert actions.dtype == np.float32
    np.testing.assert_array_equal(actions[0], [1.0, 0.0, 1.0])
    assert actions[1, 0] == -1.0 and actions[1, 1] == 0.5 and np.isnan(actions[1, 2])
    single = policy(np.zeros((8, 7), np.float32), np.zeros(7, np.float32))
    assert single.shape == (3,)
