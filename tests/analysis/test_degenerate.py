"""Thin or broken data never crashes the analysis: every affected test says why it did not run,
with no statistic, no p-value and no support, and the report is still written."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from interpretrt.analysis import AnalysisOptions, StudyData, analyse, run_analysis
from interpretrt.analysis.mixed_models import improvement
from tests.analysis.helpers import empty_runs, empty_trials, small_study

NED = "not enough data (needs ≥2 per condition)"


def _all_tests(result) -> list:
    return [*result.nominal.values(), *result.hypotheses.values(), *result.secondary.values(),
            *result.improvement.values()]


def test_one_participant_per_condition(tmp_path: Path) -> None:
    data = small_study(seed=3, n_per_condition=1)
    result = run_analysis(data, tmp_path)
    for test in _all_tests(result):
        assert test.statistic is None and test.p is None and not test.supported, test.key
        assert NED in test.verdict, test.key
    assert result.robustness_model is None
    json.loads(result.to_json())
    html = Path(result.report).read_text()
    assert NED in html and "Not analysed" in html
    assert len(pd.read_csv(result.results_csv)) == 12


def test_two_participants_per_condition_run() -> None:
    result = analyse(small_study(seed=4, n_per_condition=2))
    assert result.hypotheses["H1"].p is not None
    assert result.hypotheses["H1"].df is not None
    assert result.robustness_model is not None and result.robustness_model.n_participants == 4
    assert all(r.p is not None for r in result.improvement.values())


def test_empty_columns_only_affect_their_tests() -> None:
    data = small_study(seed=5, n_per_condition=3)
    people = data.participants.assign(sus_sum=np.nan, perception_seen=np.nan)
    found = analyse(StudyData.from_frames(people, data.evaluation_runs, data.trials))
    assert found.hypotheses["H6"].p is None and NED in found.hypotheses["H6"].verdict
    assert found.hypotheses["H5"].p is None
    assert found.hypotheses["H1"].p is not None


def test_no_runs_and_no_trials() -> None:
    data = small_study(seed=6, n_per_condition=3)
    found = analyse(StudyData.from_frames(data.participants, empty_runs(), empty_trials()))
    for key in ("H2", "H3", "H4"):
        assert found.hypotheses[key].p is None and NED in found.hypotheses[key].verdict
    assert found.robustness_model is None
    assert all(r.p is None for r in found.improvement.values())


def test_every_eas_empty_and_one_condition_only() -> None:
    data = small_study(seed=7, n_per_condition=3)
    runs = data.evaluation_runs.assign(eas=np.nan)
    found = analyse(StudyData.from_frames(data.participants, runs, data.trials))
    assert all(found.hypotheses[k].p is None for k in ("H2", "H3", "H4"))
    # Without noise runs, H4 cannot run but H2 and H3 still do.
    runs = data.evaluation_runs[~data.evaluation_runs["suite_condition"].str.startswith("noise")]
    found = analyse(StudyData.from_frames(data.participants, runs, data.trials))
    assert found.hypotheses["H4"].p is None and found.hypotheses["H2"].p is not None


def test_no_variance_is_a_note_not_a_crash() -> None:
    data = small_study(seed=8, n_per_condition=3)
    people = data.participants.assign(demo_steps=5000, perception_seen=4)
    found = analyse(StudyData.from_frames(people, data.evaluation_runs, data.trials))
    assert found.hypotheses["H1"].p is None
    assert "no variance" in found.hypotheses["H1"].verdict
    assert found.hypotheses["H5"].p == 1.0 and not found.hypotheses["H5"].supported  # all ties


def test_a_mixed_model_that_cannot_be_estimated_says_so() -> None:
    """Identical speeds on every trial: statsmodels warns (boundary / ConvergenceWarning) and
    the standard error is undefined; the warnings are in the result's notes."""
    trials = pd.DataFrame({"participant_id": np.repeat([1, 2, 3, 4], 4),
                           "condition": np.repeat(["interpret", "baseline"] * 2, 4),
                           "trial_index": np.tile([1, 2, 3, 4], 4), "nominal_eas": 40.0})
    found = improvement(trials, frozenset({1, 2, 3, 4}), AnalysisOptions())
    for result in found.values():
        assert result.p is None and not result.supported
        assert any("ConvergenceWarning" in note for note in result.notes)
        assert result.model is not None and result.model.warnings


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_a_fit_that_fails_is_reported() -> None:
    """Speeds of ±1e300 make statsmodels' fit raise (a singular matrix): the result says so."""
    trials = pd.DataFrame({"participant_id": np.repeat([1, 3, 5], 2),
                           "condition": "interpret", "trial_index": np.tile([1, 2], 3),
                           "nominal_eas": [1e300, -1e300, 1e300, 1e-300, 0.0, 1e300]})
    result = improvement(trials, frozenset({1, 3, 5}), AnalysisOptions())["interpret"]
    assert result.p is None and result.statistic is None and not result.supported
    assert "the mixed model could not be fitted (LinAlgError" in result.verdict
    assert result.model is not None and result.model.error.startswith("LinAlgError")


def test_a_boundary_fit_keeps_the_warning() -> None:
    trials = pd.DataFrame({"participant_id": np.repeat([1, 3, 5], 2),
                           "condition": "interpret", "trial_index": np.tile([1, 2], 3),
                           "nominal_eas": [40.1, 39.2, 41.7, 40.3, 38.8, 40.9]})
    result = improvement(trials, frozenset({1, 3, 5}), AnalysisOptions())["interpret"]
    assert result.p is not None and not result.supported
    assert any("ConvergenceWarning" in note and "boundary" in note for note in result.notes)


def test_a_falling_slope_is_called_falling() -> None:
    trials = pd.DataFrame({"participant_id": np.repeat([1, 2, 3], 4),
                           "condition": "baseline", "trial_index": np.tile([1, 2, 3, 4], 3),
                           "nominal_eas": [50, 45.5, 41, 35.5, 52, 46, 42.5, 37, 48, 44, 38.5, 34]})
    result = improvement(trials, frozenset({1, 2, 3}), AnalysisOptions())["baseline"]
    assert result.estimate < 0 and not result.supported
    assert "falls with each train-and-test" in result.verdict


def test_options_are_checked() -> None:
    with pytest.raises(ValueError, match="alpha"):
        AnalysisOptions(alpha=1.5)
    with pytest.raises(ValueError, match="margin"):
        AnalysisOptions(sus_margin=-1)
