"""The evaluation suite: lockstep equals single rollouts, workers agree, tables have the columns."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from interpretrt.carracing.rollout import PolicyOutputError, rollout
from interpretrt.carracing.start import StartConfig
from interpretrt.carracing.suite import (
    RESULT_COLUMNS,
    RunResult,
    RunSpec,
    evaluate,
    results_table,
    run_lockstep,
    summarise,
    write_results,
)
from tests.simulator.policies import centre_follower, make_centre_follower, small_mlp_artifact

# Short runs keep the CPU budget: what matters is that every slot's episode matches.
RUNS = [
    RunSpec("nominal", 3, max_steps=60),
    RunSpec("unseen", 8, StartConfig(fraction=0.5, lateral_offset=0.1, speed=10.0), max_steps=45),
    RunSpec("edge", 3, StartConfig(fraction=0.2, heading_offset=0.6, speed=80.0), max_steps=70),
    RunSpec("edge", 3, StartConfig(tile=40, lateral_offset=-0.18, speed=0.0), max_steps=30),
    RunSpec("unseen", 8, StartConfig(tile=7, speed=55.0), max_steps=50),
    RunSpec("noise_high", 3, noise="high", noise_seed=1, max_steps=40),
    RunSpec("noise_high", 3, noise="high", noise_seed=2, max_steps=40),
]


@pytest.fixture(scope="module")
def lockstep() -> list[RunResult]:
    # batch 2 < 5 runs: slots are refilled from the queue as episodes end
    return run_lockstep(centre_follower, RUNS, batch=2)


def test_lockstep_results_equal_single_rollouts(lockstep: list[RunResult]) -> None:
    for run, result in zip(RUNS, lockstep, strict=True):
        alone = rollout(centre_follower, run.track_seed, run.start, run.noise, run.max_steps,
                        noise_seed=run.noise_seed)
        assert result.spec == run
        assert result.steps == alone.metrics["steps"]
        assert result.eas == alone.metrics["eas"]
        assert result.tiles == alone.metrics["tiles_covered"]
        assert result.off_track_s == alone.metrics["off_track_s"]


def test_the_table_has_the_columns(lockstep: list[RunResult], tmp_path: Path) -> None:
    rows = results_table(lockstep)
    assert list(rows[0]) == list(RESULT_COLUMNS)
    for column in ("condition", "track_seed", "eas", "tiles", "time_s", "completed",
                   "off_track_s", "start_speed", "heading_offset", "lateral_offset"):
        assert column in RESULT_COLUMNS
    summary = summarise(lockstep)
    assert [row["condition"] for row in summary] == ["nominal", "unseen", "edge", "noise_high"]
    edge = summary[2]
    assert edge["n"] == 2
    assert edge["mean_eas"] == pytest.approx(np.mean([lockstep[2].eas, lockstep[3].eas]))
    assert 0.0 <= edge["completion_rate"] <= 1.0

    written = write_results(lockstep, tmp_path / "runs.csv")
    with written.open() as handle:
        read = list(csv.DictReader(handle))
    assert [row["condition"] for row in read] == [r.spec.condition for r in lockstep]
    assert float(read[1]["eas"]) == pytest.approx(lockstep[1].eas)

    import pyarrow.parquet as pq

    table = pq.read_table(write_results(lockstep, tmp_path / "runs.parquet"))
    assert table.column_names == list(RESULT_COLUMNS)
    assert table.column("steps").to_pylist() == [r.steps for r in lockstep]
    with pytest.raises(ValueError, match="csv or .parquet"):
        write_results(lockstep, tmp_path / "runs.xlsx")


@pytest.mark.slow
def test_two_worker_processes_agree_with_one(lockstep: list[RunResult]) -> None:
    progress: list[int] = []
    results = evaluate(make_centre_follower, RUNS, processes=2, batch=2,
                       progress=progress.append)
    assert [r.row() for r in results] == [r.row() for r in lockstep]
    assert sum(progress) == len(RUNS)


def test_a_bad_policy_batch_is_refused() -> None:
    def short(tiles: np.ndarray, indicators: np.ndarray) -> np.ndarray:
        return np.zeros((len(tiles) - 1, 3), np.float32)

    with pytest.raises(PolicyOutputError, match="batch"):
        run_lockstep(short, RUNS[:3])


@pytest.mark.slow
def test_an_artefact_is_evaluated_in_the_sandbox() -> None:
    from interpretrt.carracing.suite import evaluate_artifact
    from interpretrt.policy.artifact import load_artifact
    from interpretrt.policy.loading import model_from_artifact
    from interpretrt.policy.runtime import as_batch_policy

    mlp_artifact = small_mlp_artifact()
    runs = RUNS[:3] + RUNS[-1:]
    sandboxed = evaluate_artifact(mlp_artifact, runs, processes=2)
    # An MLP artefact holds no structure code, so it may also run here for comparison; on one
    # thread like the sandbox child, so that the matrix products round the same way.
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        policy = as_batch_policy(model_from_artifact(load_artifact(mlp_artifact)))
        here = run_lockstep(policy, runs)
    finally:
        torch.set_num_threads(threads)
    assert [r.row() for r in sandboxed] == [r.row() for r in here]


def test_noise_streams_differ_by_noise_seed() -> None:
    one = rollout(centre_follower, 3, noise="high", noise_seed=1, max_steps=40)
    two = rollout(centre_follower, 3, noise="high", noise_seed=2, max_steps=40)
    clean = rollout(centre_follower, 3, max_steps=40)
    assert not np.array_equal(one.x, two.x)
    assert not np.array_equal(one.x, clean.x)
