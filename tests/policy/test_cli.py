"""`interpret check-structure` as a real subprocess: verdicts and exit codes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from tests.policy.sample_code import DATA_DEPENDENT, LANE_KEEPER, STALLS_IN_HAIRPINS

pytestmark = pytest.mark.slow  # each run starts a Python with torch and a fork server


def run_cli(*args: str) -> subprocess.CompletedProcess[str]:
    command = [str(Path(sys.executable).parent / "interpret"), *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=180,
                          env={"COLUMNS": "120", "PATH": "/usr/bin:/bin"})


@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    paths = {
        "warned.py": STALLS_IN_HAIRPINS,
        "hostile.py": "import os\n" + LANE_KEEPER,
        "reply.txt": f"[Structure Description]\nKeeps centred.\n\n**[Code]**\n```python\n"
                     f"{LANE_KEEPER}```\n",
        "prose.txt": "I could not write any code, sorry.",
    }
    for name, text in paths.items():
        (tmp_path / name).write_text(text)
    return {name: tmp_path / name for name in paths}


def test_an_accepted_structure_exits_0(files: dict[str, Path]) -> None:
    good = run_cli("check-structure", str(files["reply.txt"]))
    assert good.returncode == 0, good.stderr
    assert "Accepted" in good.stdout and "left edge" in good.stdout


def test_refusals_exit_2_and_other_errors_exit_1(files: dict[str, Path], tmp_path: Path) -> None:
    hostile = run_cli("check-structure", str(files["hostile.py"]))
    assert hostile.returncode == 2 and "Refused" in hostile.stdout and "`os`" in hostile.stdout
    prose = run_cli("check-structure", str(files["prose.txt"]))
    assert prose.returncode == 2 and "[Code]" in prose.stdout
    assert run_cli("check-structure", str(tmp_path / "missing.py")).returncode == 1


def test_json_report_with_warnings(files: dict[str, Path]) -> None:
    result = run_cli("check-structure", "--json", str(files["warned.py"]))
    report = json.loads(result.stdout)
    assert result.returncode == 0 and report["ok"] is True
    assert report["params_without_grad"] == ["unused"]
    assert any("never move off the start line" in w for w in report["warnings"])


def test_train_without_a_structure_trains_the_fixed_one(tmp_path: Path) -> None:
    out = tmp_path / "fixed.safetensors"
    result = run_cli("train", "--demos", "1", "--batches", "20", "--no-rollout",
                     "--out", str(out))
    assert result.returncode == 0, result.stdout + result.stderr
    assert "training the fixed structure" in result.stdout
    assert "Trained in" in result.stdout and out.stat().st_size > 0


def test_train_a_feature_mlp_from_instructions() -> None:
    result = run_cli("train", "--model", "feature_mlp", "--instructions",
                     "slow down before turns", "--demos", "1", "--batches", "20", "--no-rollout")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "Trained in" in result.stdout


def test_train_says_when_the_step_could_not_be_compiled(tmp_path: Path) -> None:
    structure = tmp_path / "branchy.py"
    structure.write_text(DATA_DEPENDENT)
    result = run_cli("train", "--structure", str(structure), "--demos", "1", "--batches", "20",
                     "--no-rollout")
    assert result.returncode == 0, result.stdout + result.stderr
    assert "could not be compiled (it reads tensor values in Python" in " ".join(
        result.stdout.split())
