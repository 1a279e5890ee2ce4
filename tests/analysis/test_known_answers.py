"""The paper's own numbers, from its summary statistics and from data with exactly those moments.

The paper prints means, SDs and n per condition; scipy's ttest_ind_from_stats gives the t and p
from those, and our functions, fed samples rescaled to exactly those means and SDs, must give
the same t, df and p to 3 decimals. H5's ratings are reconstructed exactly: the only pair of
1-7 rating sets with the printed n, means, SDs and medians whose U is 86 (it also gives the
printed Shapiro-Wilk p of 0.0019).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy import optimize, stats
from statsmodels.stats.weightstats import CompareMeans, DescrStatsW

from interpretrt.analysis import AnalysisOptions, StudyData, apply_exclusions, comparisons
from tests.analysis.helpers import empty_runs, empty_trials, exact_sample, people_frame

N = 17
NOMINAL = {"interpret": (51.488, 11.119), "baseline": (49.591, 12.364)}
DEMOS = {"interpret": (5454.529, 3315.882), "baseline": (9699.118, 6233.427)}
SUS = {"interpret": (27.765, 2.969), "baseline": (27.824, 2.856)}
MINUTES = {"interpret": (35.919, 12.082), "baseline": (28.489, 14.138)}
# Counts of the ratings 1..7 (seen track), the unique reconstruction described above.
PERCEPTION_COUNTS = {"interpret": [1, 0, 0, 1, 7, 5, 3], "baseline": [1, 1, 4, 2, 5, 3, 1]}


def _samples(moments: dict[str, tuple[float, float]], seed: int) -> tuple[np.ndarray, np.ndarray]:
    return (exact_sample(seed, N, *moments["interpret"]),
            exact_sample(seed + 1, N, *moments["baseline"]))


def _welch_df(a: np.ndarray, b: np.ndarray) -> float:
    return float(CompareMeans(DescrStatsW(a), DescrStatsW(b)).dof_satt())


@pytest.mark.parametrize(("moments", "t", "df", "p"), [
    (NOMINAL, -0.470, 31.65, 0.641),
    (DEMOS, 2.479, 24.38, 0.020),
    (SUS, 0.059, 31.95, None),
    (MINUTES, -1.647, 31.24, 0.110),
])
def test_summary_statistics_reproduce_the_papers_welch_tests(moments, t, df, p) -> None:
    (m_i, sd_i), (m_b, sd_b) = moments["interpret"], moments["baseline"]
    result = stats.ttest_ind_from_stats(m_b, sd_b, N, m_i, sd_i, N, equal_var=False)
    assert result.statistic == pytest.approx(t, abs=1e-3)
    if p is not None:
        assert result.pvalue == pytest.approx(p, abs=1e-3)
    interpret, baseline = _samples(moments, seed=3)
    assert _welch_df(baseline, interpret) == pytest.approx(df, abs=5e-3)


def test_our_nominal_tests_match_the_paper() -> None:
    interpret, baseline = _samples(NOMINAL, seed=11)
    people = people_frame({"nominal_eas": (interpret, baseline)})
    found = comparisons.nominal_performance(people, AnalysisOptions())
    welch, tost = found["welch"], found["tost"]
    assert welch.statistic == pytest.approx(-0.470, abs=1e-3)
    assert welch.df == pytest.approx(31.65, abs=5e-3)
    assert welch.p == pytest.approx(0.641, abs=1e-3)
    assert not welch.supported  # no difference
    assert welch.groups["interpret"].mean == pytest.approx(51.488)
    assert welch.groups["baseline"].sd == pytest.approx(12.364)
    # TOST with bounds ±9: p = 0.0439 in the paper, equivalence shown.
    assert tost.p == pytest.approx(0.0439, abs=5e-4)
    assert tost.supported
    assert "equivalent within ±9" in tost.verdict


def test_our_h1_matches_the_paper() -> None:
    interpret, baseline = _samples(DEMOS, seed=21)
    people = people_frame({"demo_steps": (interpret, baseline)})
    h1 = comparisons.demonstration_steps(people, AnalysisOptions())
    assert (round(h1.statistic, 3), round(h1.df, 2), round(h1.p, 3)) == (2.479, 24.38, 0.020)
    assert h1.supported
    assert h1.estimate == pytest.approx(5454.529 - 9699.118)
    assert h1.verdict.startswith("Supported")


def test_completion_time_matches_the_paper() -> None:
    interpret, baseline = _samples(MINUTES, seed=31)
    people = people_frame({"completion_minutes": (interpret, baseline)})
    result = comparisons.completion_time(people, AnalysisOptions())
    assert (round(result.statistic, 3), round(result.df, 2), round(result.p, 3)) == \
        (-1.647, 31.24, 0.110)


def test_sus_margin_that_reproduces_the_papers_p() -> None:
    """The paper's t(31.95) = 0.059 is the raw difference's; the margin that makes the
    one-sided p 0.0235 is 2.123 SUS points, and the default 2.1 gives 0.0247."""
    interpret, baseline = _samples(SUS, seed=41)
    people = people_frame({"sus_sum": (interpret, baseline)})

    def p_at(margin: float) -> float:
        result = comparisons.usability(people, AnalysisOptions(sus_margin=margin))
        assert result.p is not None
        return result.p

    backed_out = optimize.brentq(lambda m: p_at(m) - 0.0235, 0.5, 5.0)
    assert backed_out == pytest.approx(2.123, abs=1e-3)
    h6 = comparisons.usability(people, AnalysisOptions())
    assert h6.extra["margin"] == 2.1
    assert h6.extra["t_raw"] == pytest.approx(0.059, abs=1e-3)
    assert h6.df == pytest.approx(31.95, abs=5e-3)
    assert h6.statistic == pytest.approx(2.043, abs=1e-3)  # the margin-shifted t
    assert h6.p == pytest.approx(0.0235, abs=1.5e-3)
    assert h6.alternative == "larger"
    assert h6.supported


def test_h5_reconstructed_ratings_give_the_papers_u() -> None:
    ratings = {c: np.repeat(np.arange(1, 8), counts).astype(float)
               for c, counts in PERCEPTION_COUNTS.items()}
    people = people_frame({"perception_seen": (ratings["interpret"], ratings["baseline"])})
    h5 = comparisons.perception_seen(people, AnalysisOptions())
    groups = h5.groups
    assert (round(groups["interpret"].mean, 3), round(groups["interpret"].sd, 3)) == \
        (5.353, 1.412)
    assert (round(groups["baseline"].mean, 3), round(groups["baseline"].sd, 3)) == \
        (4.294, 1.611)
    assert groups["interpret"].median == groups["baseline"].median == 5.0
    assert h5.statistic == 86.0
    assert h5.p == pytest.approx(0.0393, abs=1e-4)
    assert h5.extra["shapiro_p_interpret"] == pytest.approx(0.0019, abs=1e-4)
    assert h5.supported


def test_exclusion_reproduces_the_papers_pooled_statistics() -> None:
    """34 participants with the paper's group moments plus the removed one at 7.288: the pooled
    N = 35, M = 49.303, SD = 13.581, and 7.288 lies more than 3 SD below."""
    interpret, baseline = _samples(NOMINAL, seed=51)
    people = people_frame({"nominal_eas": (interpret, np.append(baseline, 7.288))})
    data = StudyData.from_frames(people, empty_runs(), empty_trials())
    outcome = apply_exclusions(data, 3.0)
    assert outcome.pooled_n == 35
    assert outcome.pooled_mean == pytest.approx(49.303, abs=1e-3)
    assert outcome.pooled_sd == pytest.approx(13.581, abs=1e-3)
    [excluded] = outcome.excluded
    assert excluded.participant_id == 35 and excluded.kind == "outlier"
    # The reason names the value, the pooled mean and SD (the paper's are rounded group moments).
    assert "7.288" in excluded.reason and "M = 49.30" in excluded.reason
    assert "SD = 13.58" in excluded.reason and "3.09 SD" in excluded.reason
    assert len(outcome.analysed) == 34
