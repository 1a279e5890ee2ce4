"""`interpret evaluate` and `interpret bench sim`, run as the real command in a subprocess."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from interpretrt.carracing.suite import RESULT_COLUMNS
from tests.simulator.policies import small_mlp_artifact

# The console script installed beside this interpreter: the command a person types.
INTERPRET = [str(Path(sys.executable).parent / "interpret")]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*INTERPRET, *args], capture_output=True, text=True, timeout=300,
                          check=False)


@pytest.mark.slow
def test_evaluate_the_expert_quick_profile_to_parquet(tmp_path: Path) -> None:
    out = tmp_path / "runs.parquet"
    done = _run("evaluate", "expert", "--train-seed", "4", "--profile", "quick",
                "--out", str(out))
    assert done.returncode == 0, done.stderr
    for condition in ("nominal", "unseen", "edge", "noise_low", "noise_high"):
        assert condition in done.stdout
    table = pq.read_table(out)
    assert table.column_names == list(RESULT_COLUMNS) and table.num_rows == 10


def test_evaluate_refuses_an_unknown_policy_and_profile(tmp_path: Path) -> None:
    done = _run("evaluate", "nobody")
    assert done.returncode != 0 and "neither a teacher" in done.stderr
    done = _run("evaluate", "expert", "--profile", "huge")
    assert done.returncode != 0 and "quick" in done.stderr


@pytest.mark.slow
def test_bench_sim_quick_prints_the_figures() -> None:
    done = _run("bench", "sim", "--quick", "--json")
    assert done.returncode == 0, done.stderr
    figures = json.loads(done.stdout)
    for key in ("stock_steps_per_s", "steps_per_s", "ratio", "suite_rollouts", "suite_seconds"):
        assert figures[key] > 0
    assert figures["suite_rollouts"] == 10
    assert figures["ratio"] == pytest.approx(
        figures["steps_per_s"] / figures["stock_steps_per_s"], rel=0.01)


@pytest.mark.slow
def test_evaluate_a_policy_artefact_file(tmp_path: Path) -> None:
    artefact = tmp_path / "mlp.safetensors"
    artefact.write_bytes(small_mlp_artifact())
    out = tmp_path / "runs.csv"
    done = _run("evaluate", str(artefact), "--train-seed", "3", "--profile", "quick",
                "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "noise_high" in done.stdout
    assert out.read_text().splitlines()[0].split(",") == list(RESULT_COLUMNS)
