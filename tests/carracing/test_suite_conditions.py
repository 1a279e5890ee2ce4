"""The suite's conditions: reproducible from the training seed, sized by profile."""

from __future__ import annotations

import pytest

from interpretrt.carracing.start import NOMINAL_START
from interpretrt.carracing.suite_conditions import (
    CONDITIONS,
    PROFILES,
    SuiteProfile,
    get_profile,
    suite_runs,
    unseen_track_seeds,
)


def test_same_seed_same_runs_and_other_seed_other_runs() -> None:
    first, again, other = suite_runs(3), suite_runs(3), suite_runs(4)
    assert [r.to_dict() for r in first] == [r.to_dict() for r in again]
    assert [r.to_dict() for r in first] != [r.to_dict() for r in other]


def test_paper_profile_has_the_papers_sizes() -> None:
    runs = suite_runs(11, "paper")
    counts = {c: sum(r.condition == c for r in runs) for c in CONDITIONS}
    assert counts == {"nominal": 1, "unseen": 470, "edge": 46, "noise_low": 1, "noise_high": 1}
    # the paper's robustness table (10 x 47 + 46 + 2) plus the nominal run
    assert len(runs) == 519
    assert [r.index for r in runs] == list(range(519))
    assert all(r.max_steps == 1000 for r in runs)


def test_conditions_are_what_the_paper_describes() -> None:
    train_seed = 11
    runs = suite_runs(train_seed, "paper")
    nominal = [r for r in runs if r.condition == "nominal"]
    assert nominal[0].start == NOMINAL_START and nominal[0].track_seed == train_seed
    assert nominal[0].noise is None
    unseen = [r for r in runs if r.condition == "unseen"]
    seeds = {r.track_seed for r in unseen}
    assert len(seeds) == 10 and train_seed not in seeds
    assert all(sum(r.track_seed == s for r in unseen) == 47 for s in seeds)
    starts = {r.start for r in unseen}
    assert len({s.speed for s in starts}) > 40  # speed, heading and position all vary
    assert len({s.heading_offset for s in starts}) > 40
    assert len({s.fraction for s in starts}) > 40
    edge = [r for r in runs if r.condition == "edge"]
    assert {r.track_seed for r in edge} == {train_seed}
    assert len({r.start for r in edge}) == 46
    assert any(abs(r.start.lateral_offset) > 0.12 for r in edge)
    assert any(abs(r.start.heading_offset) > 0.4 for r in edge)
    assert any(r.start.speed == 0.0 for r in edge) and any(r.start.speed > 75 for r in edge)
    for condition, level in (("noise_low", "low"), ("noise_high", "high")):
        (noisy,) = [r for r in runs if r.condition == condition]
        assert noisy.noise == level and noisy.start == NOMINAL_START
        assert noisy.track_seed == train_seed


def test_quick_profile_is_a_handful_per_condition() -> None:
    runs = suite_runs(5, "quick")
    sizes = PROFILES["quick"].sizes()
    assert len(runs) == sum(sizes.values()) <= 12
    assert {r.condition for r in runs} == set(CONDITIONS)


def test_growing_one_condition_leaves_the_others_alone() -> None:
    small = suite_runs(5, SuiteProfile("a", unseen_tracks=2, starts_per_track=3, edge_starts=4))
    big = suite_runs(5, SuiteProfile("b", unseen_tracks=3, starts_per_track=3, edge_starts=4))
    edge = lambda runs: [r.start for r in runs if r.condition == "edge"]  # noqa: E731
    assert edge(small) == edge(big)
    assert unseen_track_seeds(5, 2) == unseen_track_seeds(5, 3)[:2]


def test_bad_profile_and_seed_are_refused_by_name() -> None:
    with pytest.raises(ValueError, match="quick"):
        get_profile("huge")
    with pytest.raises(ValueError, match="train_seed"):
        suite_runs(-1)
    with pytest.raises(ValueError, match="max_steps"):
        SuiteProfile("x", max_steps=0)
