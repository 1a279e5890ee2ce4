"""check_structure: dry run, gradients, and the driving probes' warnings."""

from __future__ import annotations

import pytest

from interpretrt.policy.checks import PROBE_STATES, check_structure, dry_run
from interpretrt.policy.sandbox import SandboxLimits
from tests.policy.sample_code import FEATURES, LANE_KEEPER, STALLS_IN_HAIRPINS, UNBATCHED


def test_a_sane_structure_passes_without_warnings(warm_sandbox: float) -> None:
    report = check_structure(LANE_KEEPER)
    assert report.ok and report.error is None and report.stage == "done"
    assert report.warnings == []
    assert report.params_without_grad == []
    assert report.parameters["w_x"] == 0.5
    assert report.parameters["v_corner"] == pytest.approx(0.3)
    assert report.call_mode == "batched" and report.output_shape == [64, 3]
    assert [probe.name for probe in report.probes] == [name for name, _, _ in PROBE_STATES]
    left = next(p for p in report.probes if p.name == "left_edge")
    assert left.steer > 0  # car left of centre: steer right


def test_unbatched_code_is_checked_under_vmap(warm_sandbox: float) -> None:
    report = check_structure(UNBATCHED)
    assert report.ok and report.call_mode == "vmap"


def test_bad_driving_gets_readable_warnings(warm_sandbox: float) -> None:
    report = check_structure(STALLS_IN_HAIRPINS)
    assert report.ok  # warnings never refuse
    assert report.params_without_grad == ["unused"]
    text = " ".join(report.warnings)
    assert "`unused`" in text
    assert "never move off the start line" in text
    assert "should steer right" in text and "should steer left" in text
    assert "stop there for good" in text


def test_refused_code_stops_at_validation() -> None:
    report = check_structure("import os\n" + LANE_KEEPER)
    assert not report.ok and report.stage == "validation" and "`os`" in (report.error or "")


def test_wrong_shape_and_nan_are_errors(warm_sandbox: float) -> None:
    two = LANE_KEEPER.replace("[steer, gas, brake], dim=1", "[steer, gas], dim=1")
    report = check_structure(two)
    assert not report.ok and "(B, 3)" in (report.error or "")
    nan = LANE_KEEPER.replace("return torch.stack", "steer = steer / (speed * 0.0)\n"
                              "        return torch.stack")
    report = check_structure(nan)
    assert not report.ok and "NaN" in (report.error or "")


def test_a_runtime_error_names_its_line(warm_sandbox: float) -> None:
    broken = LANE_KEEPER.replace("tiles[:, 0:3, 0].mean(dim=1)", "tiles[:, 0:3, 0].mean(dim=5)")
    report = check_structure(broken)
    line = next(n for n, text in enumerate(broken.splitlines(), 1) if "dim=5" in text)
    assert not report.ok and f"line {line}" in (report.error or "")


def test_an_endless_init_is_a_timeout(warm_sandbox: float) -> None:
    code = LANE_KEEPER.replace("super().__init__()", "super().__init__()\n        while True:\n"
                               "            pass")
    report = check_structure(code, limits=SandboxLimits(cpu_seconds=1, wall_seconds=60))
    assert not report.ok and "CPU time" in (report.error or "")


def test_feature_layer_check(warm_sandbox: float) -> None:
    report = check_structure(FEATURES, kind="feature_mlp")
    assert report.ok and report.output_shape == [64, 4] and report.probes == []


# --- the dry run's checks are made in the parent, on the numbers the child sent ---------------

PATCHES_TORCH = '''
import torch
from torch import nn


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w = nn.Parameter(torch.tensor(1.0))
        torch.isfinite = lambda tensor: torch.ones_like(tensor, dtype=torch.bool)

    def forward(self, tiles, indicators):
        out = torch.stack([tiles[:, 0, 0], indicators[:, 0], indicators[:, 1]], dim=1)
        return out * self.w + VALUE
'''


@pytest.mark.parametrize(("value", "expect"), [
    ("float('nan')", "NaN or infinite"),
    ("1e30", "reaches 1e+30"),
])
def test_a_structure_cannot_fake_the_output_checks(value: str, expect: str,
                                                   warm_sandbox: float) -> None:
    # Without the validator, which refuses the attribute store on torch: the parent's own check
    # on the returned numbers is what catches it.
    report = dry_run(PATCHES_TORCH.replace("VALUE", value), validate=False)
    assert not report.ok and report.stage == "dry_run"
    assert expect in (report.error or ""), report.error


def test_a_failing_line_is_quoted_from_the_parents_copy(warm_sandbox: float) -> None:
    code = PATCHES_TORCH.replace("return out * self.w + VALUE", "return out @ self.w.view(5, 5)")
    report = dry_run(code, validate=False)
    assert not report.ok
    assert "line 14 with a RuntimeError" in (report.error or ""), report.error
    assert "`return out @ self.w.view(5, 5)`" in (report.error or "")
