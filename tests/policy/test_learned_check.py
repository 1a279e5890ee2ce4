"""Checking what training learned: drives and probes of the learned values against the prior."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from interpretrt.policy.artifact import load_artifact, save_artifact
from interpretrt.policy.learned_check import (
    CHECK_STARTS,
    Drive,
    check_learned,
    compare,
    standing_share,
)
from interpretrt.policy.training import prior_artifact

INSTRUCTIONS = ["stay in the middle of the road", "slow down before sharp corners",
                "go fast on the straights"]


def _drive(name: str, problem: str | None, off: float = 0.0) -> Drive:
    what = dict((n, w) for n, w, _ in CHECK_STARTS)[name]
    return Drive(name, what, progress=0.0 if problem == "stalls" else 300.0,
                 off_track_s=off, eas=0.0, problem=problem)


def _demos(speeds: list[float]) -> list[SimpleNamespace]:
    indicators = np.zeros((len(speeds), 7), np.float32)
    indicators[:, 0] = speeds
    return [SimpleNamespace(indicators=indicators)]


def test_only_what_training_broke_is_flagged_in_words() -> None:
    prior = [_drive("start_line", None), _drive("standing_left", None),
             _drive("standing_right", "stalls"), _drive("fast_edge", None)]
    trained = [_drive("start_line", None), _drive("standing_left", "stalls"),
               _drive("standing_right", "stalls"), _drive("fast_edge", "leaves the road", 3.5)]
    flags = compare(trained, prior, _demos([0.4] * 500))
    assert [(f.kind, f.start) for f in flags] == [("stalls", "standing_left"),
                                                 ("leaves the road", "fast_edge")]
    assert flags[0].message == ("After this training the car no longer starts from standing: "
                                "the demonstrations rarely show starting from rest.")
    assert "leaves the road fast near the edge of the road (3.5 s off it" in flags[1].message
    # a standing start the demonstrations do show is said differently
    shown = compare(trained, prior, _demos([0.0] * 100 + [0.4] * 100))
    assert "50% of the demonstration steps are at a standstill" in shown[0].message
    assert standing_share(_demos([0.0, 0.5, 0.5, 0.5])) == 0.25


def test_a_new_probe_warning_is_flagged_an_old_one_is_not() -> None:
    flags = compare([], [], [], {"hairpin_crawl": "Crawling ... stop there for good.",
                                 "left_edge": "At the edge ..."},
                    {"left_edge": "At the edge (other numbers) ..."})
    assert [(f.kind, f.start) for f in flags] == [("probe", "hairpin_crawl")]
    assert flags[0].message.startswith("After this training: Crawling")


@pytest.mark.slow
def test_a_model_that_no_longer_moves_is_caught_and_its_prior_is_not(
        warm_sandbox: float) -> None:
    from interpretrt.restructurer.offline import OfflineRestructurer

    structure = OfflineRestructurer().restructure(INSTRUCTIONS)
    prior = prior_artifact(structure.code)
    broken = load_artifact(prior)
    # what #13 saw: steering cuts the throttle so hard that, steering back to the road from a
    # standing start off the centre line, the car never gets any gas
    broken.weights["core.w_traction"] = broken.weights["core.w_traction"] * 0.0 + 10.0
    check = check_learned(save_artifact(broken), prior, track_seed=0)
    assert all(drive.problem is None for drive in check.prior)
    stalled = {f.start for f in check.flags if f.kind == "stalls"}
    assert {"standing_left", "standing_right", "standing_turned"} <= stalled
    assert not check.ok and check.to_dict()["messages"][0].startswith("After this training")
    same = check_learned(prior, prior, track_seed=0)
    assert same.ok and same.flags == []
