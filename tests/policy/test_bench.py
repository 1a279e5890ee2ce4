"""The training bench runs and reports every figure it promises."""

from __future__ import annotations

import pytest
from rich.console import Console

from interpretrt.bench.train import run_train_bench
from interpretrt.cli.policy import train_headline

pytestmark = pytest.mark.slow  # six full 800-batch trainings


def test_bench_reports_its_figures(warm_sandbox: float) -> None:
    figures = run_train_bench(naive_batches=1, samples=2000, include_offline=False, repeats=1)
    for key in ("structured_s", "mlp_s", "naive_s", "speedup"):
        assert figures[key] > 0, key
    assert figures["offline_restructure_s"] is None
    assert figures["speedup"] == pytest.approx(figures["naive_s"] / figures["structured_s"])
    assert figures["naive_s"] == pytest.approx(figures["naive_measured_s"] * 800)
    assert figures["repeats"] == 1
    assert figures["structured_runs_s"] == [pytest.approx(figures["structured_s"], abs=1e-4)]
    # the built-in bench structure compiles, and the eager baseline ran in the same child
    assert figures["structured_step"] == "compiled", figures["structured_step_note"]
    assert figures["mlp_step"] == "compiled"
    assert 0 < figures["structured_compile_s"] < figures["structured_s"]
    assert figures["structured_compiled_speedup"] == pytest.approx(
        figures["structured_eager_s"] / figures["structured_s"])
    # the headline the command prints without --json: each comparison against its goal
    console = Console(record=True, width=200)
    console.print(train_headline(figures))
    text = console.export_text()
    assert "structure (compiled step" in text and "eager autograd" in text
    verdict = "meets" if figures["structured_s"] < 1.0 else "misses"
    assert f"< 1 s: {verdict}" in text and ">= 100x: meets" in text
    assert "offline restructure" not in text  # not measured in this run
