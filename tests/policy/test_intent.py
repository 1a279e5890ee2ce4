"""Training that keeps intent: the prior anchor, held-out segments, instruction certainty."""

from __future__ import annotations

import numpy as np
import pytest

from interpretrt.policy.errors import TrainingError
from interpretrt.policy.intent import anchor_strength, holdout_split, instruction_certainty
from interpretrt.policy.training import BCConfig, train
from tests.policy.data import synthetic_arrays
from tests.policy.sample_code import LANE_KEEPER


def _distance(result) -> float:  # type: ignore[no-untyped-def]
    return sum(abs(result.learned_params[k] - v) / max(abs(v), 0.05)
               for k, v in result.initial_params.items())


def test_the_anchor_holds_the_prior_in_proportion_to_its_strength(warm_sandbox: float) -> None:
    data = synthetic_arrays()
    moved = {strength: _distance(train("structured", data,
                                       BCConfig(n_batches=300, anchor=strength),
                                       code=LANE_KEEPER))
             for strength in (0.0, 0.3, 30.0)}
    assert moved[0.0] > moved[0.3] > moved[30.0]
    assert moved[30.0] < 0.5 * moved[0.0]


def test_held_out_segments_keep_the_prior_when_training_does_not_help(
        warm_sandbox: float) -> None:
    tiles, indicators, actions = synthetic_arrays(n=3000)
    # the demonstrations' actions are noise: nothing in them generalises to held-out segments
    noise = np.random.default_rng(0).uniform(-1, 1, actions.shape).astype(np.float32)
    noise[:, 1:] = np.abs(noise[:, 1:])
    result = train("structured", (tiles, indicators, noise),
                   BCConfig(n_batches=200, holdout=0.25, segment_steps=100, eval_every=50),
                   code=LANE_KEEPER)
    assert result.held_out_steps == 800
    assert [batch for batch, _ in result.validation] == [0, 50, 100, 150, 200]
    best = min(result.validation, key=lambda row: row[1])
    assert result.best_batch == best[0]
    # on real data the held-out loss falls, and the kept weights are trained ones
    real = train("structured", synthetic_arrays(n=3000),
                 BCConfig(n_batches=200, holdout=0.25, eval_every=50), code=LANE_KEEPER)
    assert real.best_batch is not None and real.best_batch > 0
    assert real.validation[-1][1] < real.validation[0][1]
    if result.best_batch == 0:
        assert result.learned_params == result.initial_params


def test_holdout_split_is_whole_segments_seeded_and_disjoint() -> None:
    train_rows, held = holdout_split(1000, 0.2, 100, seed=3)
    assert len(held) == 200 and len(train_rows) == 800
    assert set(train_rows.tolist()).isdisjoint(held.tolist())
    assert set((held // 100).tolist()) == {int(i) // 100 for i in held} and len(
        set((held // 100).tolist())) == 2
    again = holdout_split(1000, 0.2, 100, seed=3)
    assert np.array_equal(again[1].numpy(), held.numpy())
    assert holdout_split(250, 0.2, 100, seed=3) is None  # three segments: nothing to spare


def test_instruction_certainty_reads_firm_and_hedged_words() -> None:
    assert instruction_certainty("always stay in the middle") == 2.0
    assert instruction_certainty("maybe slow down a bit before corners") == 0.5
    assert instruction_certainty("go fast on the straights") == 1.0
    assert (anchor_strength(["never leave the road"]) > anchor_strength(["stay on the road"])
            > anchor_strength(["try to stay on the road"]))
    assert anchor_strength([]) == 0.5 * anchor_strength(["stay on the road"])


def test_anchor_and_holdout_refuse_bad_values_and_the_mlp() -> None:
    with pytest.raises(TrainingError, match="anchor must be 0 or a positive"):
        BCConfig(anchor=-1.0)
    with pytest.raises(TrainingError, match="holdout must be a share"):
        BCConfig(holdout=0.9)
    with pytest.raises(TrainingError, match="no prior to hold it to"):
        train("mlp", synthetic_arrays(n=200), BCConfig(n_batches=5, anchor=1.0))
