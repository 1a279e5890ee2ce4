"""`interpret study simulate` end to end: a whole local system (launcher: store, Redis, gateway,
simulator, workers), four scripted participants and one who declines, the quick protocol, the
export and the analysis — real processes, real HTTP and WebSockets.

The command writes what the store held at the end (`store.json`, read through the gateway's
experimenter routes) and the gateway's `analysis.zip` into `--out`; the test checks both against
what the simulated participants saw, and the JSON's shape.
"""

from __future__ import annotations

import csv
import io
import json
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any

import pytest

pytestmark = pytest.mark.slow

HYPOTHESES = ("H1", "H2", "H3", "H4", "H5", "H6")


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], Path]:
    out = tmp_path_factory.mktemp("study") / "out"
    # Training cut to 100 batches and one worker per queue keep this to a few minutes on a
    # small machine; everything else is the quick protocol as a lab would run it.
    argv = [sys.executable, "-c", "from interpretrt.cli.main import main; main()",
            "study", "simulate", "--participants", "4", "--quick", "--json", "--decline", "1",
            "--workers-per-queue", "1", "--train-batches", "100", "--arrival-spread", "0",
            "--no-progress", "--out", str(out)]
    result = subprocess.run(argv, capture_output=True, text=True, timeout=560)
    lines = [line for line in result.stdout.splitlines() if line.strip()]
    assert len(lines) == 1, f"stdout must be one JSON object:\n{result.stdout}\n{result.stderr}"
    body = json.loads(lines[0])
    assert result.returncode == 0, f"{body.get('simulation', {}).get('failures')}\n" \
                                   f"{result.stderr[-3000:]}"
    return body, out


def test_the_json_has_the_analysis_and_the_timings(run: tuple[dict[str, Any], Path]) -> None:
    body, _ = run
    counts = body["participants"]
    assert counts["total"]["analysed"] + counts["total"]["excluded"] == 4
    assert counts["total"]["withdrawn"] == 1
    assert counts["interpret"]["enrolled"] + counts["baseline"]["enrolled"] == 5
    assert set(HYPOTHESES) <= set(body["hypotheses"])
    for key in HYPOTHESES:
        test = body["hypotheses"][key]
        assert {"test", "statistic", "p", "supported"} <= set(test)
        assert isinstance(test["supported"], bool)
    assert any(item["kind"] == "withdrawn" and item["reason"] for item in body["excluded"])
    assert Path(body["report"]).is_file()
    timings = body["timings"]
    assert timings["total_s"] > 0
    assert {"system_start_s", "participants_s", "evaluations_s", "export_s",
            "analysis_s"} <= set(timings["phases"])
    assert {"practice", "teaching", "bonus"} <= set(timings["participant_steps"])


def test_every_participant_finished_or_withdrew(run: tuple[dict[str, Any], Path]) -> None:
    body, _ = run
    outcomes = body["simulation"]["outcomes"]
    assert len(outcomes) == 5
    assert body["simulation"]["failures"] == []
    for outcome in outcomes:
        assert outcome["error"] is None
        if outcome["label"].startswith("D"):
            assert outcome["stage"] == "withdrawn"
            continue
        assert outcome["stage"] == "done"
        assert outcome["practice_attempts"] >= 1
        assert outcome["tested_count"] >= 4
        assert outcome["bonus"] is not None and outcome["sus_sum"] is not None
        assert len(outcome["trials"]) >= 1
        assert (outcome["condition"] == "interpret") == bool(outcome["instructions"])
    conditions = [o["condition"] for o in outcomes if not o["label"].startswith("D")]
    assert sorted(conditions) == ["baseline", "baseline", "interpret", "interpret"]


def test_the_store_agrees_with_the_participants(run: tuple[dict[str, Any], Path]) -> None:
    body, out = run
    by_id = {o["participant_id"]: o for o in body["simulation"]["outcomes"]}
    store = json.loads((out / "store.json").read_text())
    assert {p["id"]: p["stage"] for p in store["participants"]} == \
        {pid: o["stage"] for pid, o in by_id.items()}
    for row in store["overview"]["participants"]:
        outcome = by_id[row["id"]]
        if outcome["stage"] == "withdrawn":
            assert row["submitted_policy_id"] is None
            continue
        assert row["tests_done"] == outcome["tested_count"]
        assert row["submission"]["trial"] == outcome["submitted_trial"]
        assert row["submission"]["bonus"] == pytest.approx(outcome["bonus"])


def test_the_export_holds_what_the_participants_did(run: tuple[dict[str, Any], Path]) -> None:
    body, out = run
    by_id = {o["participant_id"]: o for o in body["simulation"]["outcomes"]}
    with zipfile.ZipFile(out / "analysis.zip") as archive:
        rows = list(csv.DictReader(io.StringIO(archive.read("participants.csv").decode())))
        trials = list(csv.DictReader(io.StringIO(archive.read("trials.csv").decode())))
    assert {int(row["participant_id"]) for row in rows} == set(by_id)
    for row in rows:
        outcome = by_id[int(row["participant_id"])]
        assert row["condition"] == outcome["condition"]
        if outcome["stage"] == "withdrawn":
            assert row["status"] == "withdrawn"
            continue
        assert row["status"] == "complete"
        assert float(row["bonus"]) == pytest.approx(outcome["bonus"])
        assert float(row["sus_sum"]) == pytest.approx(outcome["sus_sum"])
        assert int(row["demo_steps"]) == outcome["demo_steps_used"]
        mine = [t for t in trials if int(t["participant_id"]) == outcome["participant_id"]]
        assert len(mine) == len(outcome["trials"])
