"""`interpret bench finetune`: the four models on held-out conditions, end to end."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from interpretrt.carracing.suite_conditions import CONDITIONS


def _cli(*args: str, timeout: float) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, "-c", "from interpretrt.cli.main import main; main()",
               "bench", "finetune", *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout)


def test_cli_reports_a_bad_option_plainly() -> None:
    done = _cli("--budget-s", "0", "--json", timeout=60)
    assert done.returncode == 1
    assert "fine-tuning settings out of range" in done.stderr


@pytest.mark.slow
def test_cli_json_has_the_four_models_and_holds_the_conditions_out() -> None:
    done = _cli("--json", "--profile", "micro", "--demos", "2", "--n-batches", "20",
                "--budget-s", "20", "--max-evaluations", "9", "--processes", "1",
                "--train-seed", "4", timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    report = json.loads(done.stdout)
    assert set(report["models"]) == set(CONDITIONS)
    for row in report["models"].values():
        assert set(row) == {"untrained", "structured", "finetuned", "mlp"}
        assert all(isinstance(value, float) and value >= 0 for value in row.values())
    assert set(report["margins"]) == {"unseen", "edge", "noise_low", "noise_high"}
    for name, gain in report["gain"].items():
        row = report["models"][name]
        assert gain == pytest.approx(row["finetuned"] - row["structured"])
    # the search drove only the demonstrations' starts on the training track, without noise
    held = report["held_out"]
    assert held["edge_starts_among_finetune_starts"] == 0 and 1 <= held["finetune_starts"] <= 2
    tuned = report["finetune"]
    assert 1 <= tuned["evaluations"] <= 9 and tuned["messages"]
    assert tuned["score_after"] >= tuned["score_before"]
    assert report["config"]["train_seed"] == 4 and report["config"]["recipe"] == "intent"
