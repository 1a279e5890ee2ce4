"""Between-condition tests on one value per participant: nominal speed, H1, H5, H6, time.

Sign convention (the paper's): t-statistics and U are computed as test(baseline, InterPReT), so
InterPReT being higher gives a negative t; `estimate` is always InterPReT − baseline.

    nominal_performance   Welch t-test, and TOST equivalence within ±tost_bound
    demonstration_steps   H1: Welch t-test, InterPReT uses fewer steps
    perception            H5: Mann–Whitney U on the seen-track rating, Welch on the unseen one
    usability             H6: one-sided Welch non-inferiority on the SUS sum, margin sus_margin
    completion_time       Welch t-test on the minutes taken (secondary)
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from typing import Literal, TypeVar

import numpy as np
import pandas as pd
from scipy import stats
from statsmodels.stats import weightstats

from interpretrt.analysis.options import AnalysisOptions
from interpretrt.analysis.results import (
    GroupStats,
    TestResult,
    clean_number,
    not_enough_data,
    p_text,
)

Direction = Literal["lower", "higher", "differ"]
T = TypeVar("T")
MIN_PER_CONDITION = 2


def split_by_condition(people: pd.DataFrame, column: str) -> tuple[np.ndarray, np.ndarray]:
    """(baseline values, InterPReT values) of one column, empty cells left out."""
    def values(condition: str) -> np.ndarray:
        chosen = people.loc[people["condition"] == condition, column]
        numbers: np.ndarray = pd.to_numeric(chosen, errors="coerce").dropna().to_numpy(
            dtype="float64")
        return numbers
    return values("baseline"), values("interpret")


def group_stats(baseline: np.ndarray, interpret: np.ndarray) -> dict[str, GroupStats]:
    return {"interpret": GroupStats.of(interpret), "baseline": GroupStats.of(baseline)}


def _mean_difference(groups: dict[str, GroupStats]) -> float:
    """InterPReT's mean minus the baseline's, once a test ran on both conditions."""
    interpret, baseline = groups["interpret"].mean, groups["baseline"].mean
    if interpret is None or baseline is None:
        # An infinite value survives the empty-cell filter and leaves its group without a mean.
        raise ValueError("a condition has no finite mean (an infinite value in its column?)")
    return interpret - baseline


def _enough(baseline: np.ndarray, interpret: np.ndarray) -> bool:
    return min(baseline.size, interpret.size) >= MIN_PER_CONDITION


def _quiet(call: Callable[[], T]) -> T:
    """Run a scipy/statsmodels call with its RuntimeWarnings (zero variance, ...) silenced; the
    caller turns a non-finite statistic into a note."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return call()


def _standard_error(interpret: np.ndarray, baseline: np.ndarray) -> float | None:
    """The Welch standard error of mean(InterPReT) − mean(baseline)."""
    compare = weightstats.CompareMeans.from_data(interpret, baseline)
    return clean_number(_quiet(lambda: compare.std_meandiff_separatevar))


def _points_the_claimed_way(estimate: float, direction: Direction) -> bool:
    if direction == "lower":
        return estimate < 0
    if direction == "higher":
        return estimate > 0
    return True


def _verdict(claim: str, supported: bool, p: float, alpha: float, direction_ok: bool,
             evidence: str) -> str:
    if supported:
        return f"Supported: {claim} ({evidence}; alpha = {alpha:g})."
    if p < alpha and not direction_ok:
        return (f"Not supported: the conditions differ ({evidence}) but the other way round "
                f"from the claim that {claim}.")
    return f"Not supported: no evidence at alpha = {alpha:g} that {claim} ({evidence})."


def welch_comparison(people: pd.DataFrame, column: str, *, key: str, title: str, claim: str,
                     direction: Direction, alpha: float) -> TestResult:
    """Welch's t-test of one column, t = ttest(baseline, InterPReT) as in the paper."""
    baseline, interpret = split_by_condition(people, column)
    groups = group_stats(baseline, interpret)
    test = "Welch t-test"
    if not _enough(baseline, interpret):
        return not_enough_data(key, title, claim, test, "t", groups)
    result = _quiet(lambda: stats.ttest_ind(baseline, interpret, equal_var=False))
    flipped = _quiet(lambda: stats.ttest_ind(interpret, baseline, equal_var=False))
    t, p, df = (clean_number(result.statistic), clean_number(result.pvalue),
                clean_number(result.df))
    if t is None or p is None:
        return not_enough_data(key, title, claim, test, "t", groups,
                               why="the t-test is undefined (no variance in either condition)")
    low, high = flipped.confidence_interval(0.95)
    estimate = _mean_difference(groups)
    direction_ok = _points_the_claimed_way(estimate, direction)
    supported = p < alpha and direction_ok
    evidence = (f"InterPReT {groups['interpret'].describe()}; baseline "
                f"{groups['baseline'].describe()}; t({df:.2f}) = {t:.3f}, {p_text(p)}")
    return TestResult(
        key=key, title=title, claim=claim, test=test, statistic_name="t", statistic=t, df=df,
        p=p, supported=supported, verdict=_verdict(claim, supported, p, alpha, direction_ok,
                                                   evidence),
        estimate=estimate, se=_standard_error(interpret, baseline),
        ci_low=clean_number(low), ci_high=clean_number(high), groups=groups,
        alternative="two-sided")


def nominal_performance(people: pd.DataFrame, options: AnalysisOptions) -> dict[str, TestResult]:
    """Welch t-test and TOST equivalence (±tost_bound) of the submitted policies' nominal AS."""
    welch = welch_comparison(
        people, "nominal_eas", key="nominal_welch", title="Nominal average speed",
        claim="the nominal average speed differs between InterPReT and the baseline",
        direction="differ", alpha=options.alpha)
    return {"welch": welch, "tost": nominal_equivalence(people, options)}


def nominal_equivalence(people: pd.DataFrame, options: AnalysisOptions) -> TestResult:
    """Two one-sided Welch tests: is InterPReT − baseline within ±tost_bound?"""
    bound = options.tost_bound
    baseline, interpret = split_by_condition(people, "nominal_eas")
    groups = group_stats(baseline, interpret)
    key, title, test = "nominal_tost", "Nominal average speed, equivalence", "TOST (Welch)"
    claim = f"the nominal average speeds are equivalent within ±{bound:g}"
    if not _enough(baseline, interpret):
        return not_enough_data(key, title, claim, test, "t", groups)
    p, lower, upper = _quiet(lambda: weightstats.ttost_ind(
        interpret, baseline, -bound, bound, usevar="unequal"))
    binding = lower if lower[1] >= upper[1] else upper
    t, df, p = clean_number(binding[0]), clean_number(binding[2]), clean_number(p)
    if t is None or p is None:
        return not_enough_data(key, title, claim, test, "t", groups,
                               why="the test is undefined (no variance in either condition)")
    level = 1.0 - 2.0 * options.alpha
    flipped = _quiet(lambda: stats.ttest_ind(interpret, baseline, equal_var=False))
    low, high = flipped.confidence_interval(level)
    estimate = _mean_difference(groups)
    supported = p < options.alpha
    evidence = (f"difference {estimate:.3f}, {level:.0%} CI [{low:.3f}, {high:.3f}]; "
                f"t_lower = {lower[0]:.3f}, t_upper = {upper[0]:.3f}, df = {df:.2f}, "
                f"{p_text(p)}")
    verdict = (f"Supported: {claim} ({evidence})." if supported else
               f"Not supported: equivalence within ±{bound:g} is not shown ({evidence}).")
    return TestResult(
        key=key, title=title, claim=claim, test=test, statistic_name="t", statistic=t, df=df,
        p=p, supported=supported, verdict=verdict, estimate=estimate,
        ci_low=clean_number(low), ci_high=clean_number(high), groups=groups,
        alternative="two one-sided",
        extra={"bound": bound, "t_lower": clean_number(lower[0]),
               "p_lower": clean_number(lower[1]), "t_upper": clean_number(upper[0]),
               "p_upper": clean_number(upper[1]), "ci_level": level})


def demonstration_steps(people: pd.DataFrame, options: AnalysisOptions) -> TestResult:
    """H1: InterPReT needs fewer demonstration steps (Welch t-test)."""
    return welch_comparison(
        people, "demo_steps", key="H1", title="Demonstration steps",
        claim="InterPReT needs fewer demonstration steps than the baseline",
        direction="lower", alpha=options.alpha)


def perception(people: pd.DataFrame, options: AnalysisOptions) -> dict[str, TestResult]:
    """H5: Mann–Whitney U on "drives better than me on this track"; Welch on other tracks."""
    return {"seen": perception_seen(people, options),
            "unseen": welch_comparison(
                people, "perception_unseen", key="H5_unseen",
                title="Perceived performance, other tracks",
                claim="users of InterPReT expect their agent to drive better than them on "
                      "other tracks more than users of the baseline do",
                direction="higher", alpha=options.alpha)}


def perception_seen(people: pd.DataFrame, options: AnalysisOptions) -> TestResult:
    baseline, interpret = split_by_condition(people, "perception_seen")
    groups = group_stats(baseline, interpret)
    key, title, test = "H5", "Perceived performance, seen track", "Mann–Whitney U test"
    claim = "users perceive InterPReT to drive better than them more than baseline users do"
    if not _enough(baseline, interpret):
        return not_enough_data(key, title, claim, test, "U", groups)
    result = _quiet(lambda: stats.mannwhitneyu(baseline, interpret, alternative="two-sided"))
    u, p = clean_number(result.statistic), clean_number(result.pvalue)
    if u is None or p is None:
        return not_enough_data(key, title, claim, test, "U", groups,
                               why="the U test is undefined (all ratings equal)")
    pairs = baseline.size * interpret.size
    # U counts the pairs in which the baseline rating is higher: below half, InterPReT is higher.
    direction_ok = u < pairs / 2.0
    supported = p < options.alpha and direction_ok
    evidence = (f"InterPReT {groups['interpret'].describe()}, Mdn = "
                f"{groups['interpret'].median:g}; baseline {groups['baseline'].describe()}, "
                f"Mdn = {groups['baseline'].median:g}; U = {u:.1f}, {p_text(p)}")
    extra: dict[str, float | str | None] = {"u_interpret": float(pairs - u),
                                            "common_language_effect": (pairs - u) / pairs}
    for name, values in (("interpret", interpret), ("baseline", baseline)):
        if values.size >= 3 and np.ptp(values) > 0:
            extra[f"shapiro_p_{name}"] = clean_number(stats.shapiro(values).pvalue)
    return TestResult(
        key=key, title=title, claim=claim, test=test, statistic_name="U", statistic=u, df=None,
        p=p, supported=supported,
        verdict=_verdict(claim, supported, p, options.alpha, direction_ok, evidence),
        estimate=_mean_difference(groups),
        estimate_name="difference in mean rating (InterPReT − baseline)",
        groups=groups, extra=extra)


def usability(people: pd.DataFrame, options: AnalysisOptions) -> TestResult:
    """H6: the SUS of InterPReT is no worse than the baseline's by more than sus_margin.

    One-sided Welch test of H0: mean(InterPReT) − mean(baseline) <= −margin. `statistic` is
    the margin-shifted t whose p is reported; extra["t_raw"] is the plain difference's t as
    ttest(baseline, InterPReT), which is the t the paper prints.
    """
    margin = options.sus_margin
    baseline, interpret = split_by_condition(people, "sus_sum")
    groups = group_stats(baseline, interpret)
    key, title = "H6", "System usability (SUS, 0–40)"
    test = f"one-sided Welch non-inferiority t-test (margin {margin:g})"
    claim = (f"the usability of InterPReT is no worse than the baseline's (by more than "
             f"{margin:g} SUS points)")
    if not _enough(baseline, interpret):
        return not_enough_data(key, title, claim, test, "t", groups, alternative="larger")
    t_shift, p, df = _quiet(lambda: weightstats.ttest_ind(
        interpret, baseline, alternative="larger", usevar="unequal", value=-margin))
    raw = _quiet(lambda: stats.ttest_ind(baseline, interpret, equal_var=False))
    t_shift, p, df = clean_number(t_shift), clean_number(p), clean_number(df)
    if t_shift is None or p is None:
        return not_enough_data(key, title, claim, test, "t", groups, alternative="larger",
                               why="the t-test is undefined (no variance in either condition)")
    flipped = _quiet(lambda: stats.ttest_ind(interpret, baseline, equal_var=False))
    low, high = flipped.confidence_interval(0.95)
    estimate = _mean_difference(groups)
    supported = p < options.alpha
    t_raw = clean_number(raw.statistic)
    evidence = (f"InterPReT {groups['interpret'].describe()}; baseline "
                f"{groups['baseline'].describe()}; raw t({df:.2f}) = {t_raw:.3f}, "
                f"with the margin t = {t_shift:.3f}, {p_text(p, 'p one-sided')}")
    return TestResult(
        key=key, title=title, claim=claim, test=test, statistic_name="t", statistic=t_shift,
        df=df, p=p, supported=supported,
        verdict=_verdict(claim, supported, p, options.alpha, True, evidence),
        alternative="larger", estimate=estimate, se=_standard_error(interpret, baseline),
        ci_low=clean_number(low), ci_high=clean_number(high), groups=groups,
        extra={"margin": margin, "t_raw": t_raw,
               "p_raw_two_sided": clean_number(raw.pvalue)})


def completion_time(people: pd.DataFrame, options: AnalysisOptions) -> TestResult:
    """Secondary: do the conditions take different times to complete the study?"""
    return welch_comparison(
        people, "completion_minutes", key="completion_time", title="Completion time (minutes)",
        claim="the completion times differ between InterPReT and the baseline",
        direction="differ", alpha=options.alpha)
