"""The two linear mixed-effects models (statsmodels MixedLM), their Wald tests and corrections.

Robustness, H2–H4 — every evaluation run of every analysed participant's submitted policy,
nominal runs left out, the two noise levels pooled as "noisy":

    eas ~ algo * cond + u_participant + v_track + e      (algo 1 = InterPReT, cond ref. unseen)

Participant and track are crossed random intercepts: one all-in-one group with a variance
component for each (``vc_formula``), on sparse design matrices. The contrasts InterPReT −
baseline per condition (β1, β1 + β31, β1 + β32) are Wald z-tests, Holm–Šidák corrected as one
family. H2 = unseen, H3 = edge, H4 = noisy.

Improvement over trials — per condition, every train-and-test's nominal average speed:

    nominal_eas ~ trial_index + u_participant + e

with a Wald z-test on the slope. A fit that fails or does not converge says so in the result
(the ConvergenceWarnings are kept as notes); it never raises.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
import statsmodels.formula.api as smf
from statsmodels.stats.multitest import multipletests

from interpretrt.analysis.comparisons import MIN_PER_CONDITION
from interpretrt.analysis.options import AnalysisOptions
from interpretrt.analysis.results import (
    GROUP_LABELS,
    GroupStats,
    MixedModelSummary,
    TestResult,
    clean_number,
    not_enough_data,
    p_text,
)

EVALUATION_LEVELS = ("unseen", "edge", "noisy")
LEVEL_OF_SUITE = {"unseen": "unseen", "edge": "edge", "noise_low": "noisy", "noise_high": "noisy"}
HYPOTHESIS_OF_LEVEL = {"unseen": "H2", "edge": "H3", "noisy": "H4"}
LEVEL_TITLES = {"unseen": "Unseen tracks", "edge": "Seen track, edge-case starts",
                "noisy": "Seen track, action noise"}
ROBUSTNESS_FORMULA = "eas ~ algo * cond"
ROBUSTNESS_RANDOM = "crossed random intercepts: participant, track"
IMPROVEMENT_FORMULA = "nominal_eas ~ trial_index"
IMPROVEMENT_RANDOM = "random intercept: participant"
CI_LEVEL = 0.95
# Powell first, L-BFGS if it fails. On these models statsmodels' default (BFGS, then L-BFGS)
# and L-BFGS alone sometimes stop at a lower restricted likelihood than Powell reaches, with
# other standard errors; Powell was also the fastest in our measurements (docs/analysis.md).
FIT_METHODS = ["powell", "lbfgs"]
# Sparse random-effects design matrices pay off for the full suite (~17 600 runs), not for
# small studies, where their overhead dominates.
SPARSE_ABOVE_ROWS = 2000


@dataclass(frozen=True)
class RobustnessResult:
    contrasts: Mapping[str, TestResult]  # keyed H2, H3, H4
    model: MixedModelSummary | None


@dataclass(frozen=True)
class _Fit:
    result: Any
    seconds: float
    cpu_seconds: float
    warnings: tuple[str, ...]
    error: str | None


def _fit(build: Any) -> _Fit:
    """Fit a MixedLM, keeping every warning and turning any failure into a message."""
    started, cpu_started = time.perf_counter(), time.process_time()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            result = build.fit(reml=True, method=FIT_METHODS)
            error = None
        except Exception as exc:  # a failed fit is a result, not a crash
            result, error = None, f"{type(exc).__name__}: {exc}"
    seconds, cpu = time.perf_counter() - started, time.process_time() - cpu_started
    messages = tuple(dict.fromkeys(f"{w.category.__name__}: {w.message}" for w in caught))
    return _Fit(result, seconds, cpu, messages, error)


def evaluation_frame(runs: pd.DataFrame, analysed_ids: frozenset[int]) -> pd.DataFrame:
    """The runs of the H2–H4 model: analysed participants, no nominal rows, noise pooled."""
    chosen = runs[runs["participant_id"].isin(analysed_ids)
                  & runs["suite_condition"].isin(tuple(LEVEL_OF_SUITE))].dropna(subset=["eas"])
    frame = chosen[["participant_id", "condition", "suite_condition", "track_seed",
                    "eas"]].copy()
    frame["cond"] = frame["suite_condition"].map(LEVEL_OF_SUITE)
    frame["algo"] = (frame["condition"] == "interpret").astype("int64")
    return frame.reset_index(drop=True)


def _participant_means(frame: pd.DataFrame) -> dict[str, GroupStats]:
    """Per condition, the spread of the participants' mean AS (n = participants)."""
    out = {}
    for name in ("interpret", "baseline"):
        rows = frame[frame["condition"] == name]
        out[name] = GroupStats.of(rows.groupby("participant_id")["eas"].mean().to_numpy())
    return out


def robustness(runs: pd.DataFrame, analysed_ids: frozenset[int],
               options: AnalysisOptions) -> RobustnessResult:
    """H2–H4: fit the crossed mixed model and test InterPReT − baseline per condition."""
    frame = evaluation_frame(runs, analysed_ids)
    groups_of = {level: _participant_means(frame[frame["cond"] == level])
                 for level in EVALUATION_LEVELS}
    usable = [level for level in EVALUATION_LEVELS
              if min(g.n for g in groups_of[level].values()) >= MIN_PER_CONDITION]

    def claim(level: str) -> str:
        return f"InterPReT performs better than the baseline on {LEVEL_TITLES[level].lower()}"

    def skipped(level: str, why: str, model: MixedModelSummary | None = None) -> TestResult:
        key = HYPOTHESIS_OF_LEVEL[level]
        return not_enough_data(key, f"Average speed: {LEVEL_TITLES[level]}", claim(level),
                               "Wald z-test of a mixed-model contrast, Holm–Šidák", "z",
                               groups_of[level], why=why, model=model,
                               estimate_name="contrast InterPReT − baseline")

    if not usable:
        return RobustnessResult({HYPOTHESIS_OF_LEVEL[lv]: skipped(lv, _NED) for lv in
                                 EVALUATION_LEVELS}, None)
    reference = usable[0]
    data = frame[frame["cond"].isin(usable)].copy()
    data["cond"] = pd.Categorical(data["cond"], categories=usable)
    data["track"] = data["track_seed"].astype("int64")
    data["all"] = 1
    n_tracks = int(data["track"].nunique())
    components = {"participant": "0 + C(participant_id)"}
    if n_tracks >= 2:
        components["track"] = "0 + C(track)"
    formula = ROBUSTNESS_FORMULA if len(usable) > 1 else "eas ~ algo"
    notes: list[str] = []
    if reference != "unseen":
        notes.append(f"the reference condition is {reference} (unseen has too little data)")
    if n_tracks < 2:
        notes.append("only one track: no track random intercept")
    model = smf.mixedlm(formula, data, groups="all", vc_formula=components,
                        use_sparse=len(data) > SPARSE_ABOVE_ROWS)
    fit = _fit(model)
    result = fit.result
    summary = MixedModelSummary(
        formula=formula, random_effects=ROBUSTNESS_RANDOM if n_tracks >= 2 else
        "random intercept: participant", n_obs=len(data),
        n_participants=int(data["participant_id"].nunique()), n_tracks=n_tracks,
        converged=bool(result.converged) if result is not None else None,
        seconds=round(fit.seconds, 3), cpu_seconds=round(fit.cpu_seconds, 3),
        warnings=fit.warnings, error=fit.error,
        fixed_effects=_named(result, "fe_params"),
        variance_components=_variance_components(result, list(components)))
    if result is None:
        why = f"the mixed model could not be fitted ({fit.error})"
        return RobustnessResult({HYPOTHESIS_OF_LEVEL[lv]: skipped(lv, why, summary)
                                 for lv in EVALUATION_LEVELS}, summary)
    names = list(result.fe_params.index)
    rows = []
    for level in usable:
        row = np.zeros(len(names))
        row[names.index("algo")] = 1.0
        if level != reference:
            row[names.index(_interaction_name(names, level))] = 1.0
        rows.append(row)
    contrast = result.t_test(np.vstack(rows))
    effects = np.atleast_1d(contrast.effect)
    ses = np.atleast_1d(contrast.sd)
    zs = np.atleast_1d(contrast.tvalue)
    ps = np.atleast_1d(contrast.pvalue)
    cis = np.atleast_2d(contrast.conf_int(alpha=1.0 - CI_LEVEL))
    finite = np.isfinite(ps)
    corrected = np.full(len(ps), np.nan)
    if finite.any():
        corrected[finite] = multipletests(ps[finite], alpha=options.alpha,
                                          method="holm-sidak")[1]
    if not summary.converged:
        notes.append("the mixed model did not converge: the estimates are not reliable and "
                     "no hypothesis is called supported")
    notes.extend(fit.warnings)
    out: dict[str, TestResult] = {}
    for i, level in enumerate(usable):
        key = HYPOTHESIS_OF_LEVEL[level]
        estimate, se, z = clean_number(effects[i]), clean_number(ses[i]), clean_number(zs[i])
        p, p_adj = clean_number(ps[i]), clean_number(corrected[i])
        if p is None or p_adj is None or estimate is None:
            out[key] = skipped(level, "the contrast's standard error could not be estimated",
                               summary)
            continue
        supported = bool(summary.converged) and p_adj < options.alpha and estimate > 0
        term = "β1" if level == reference else f"β1 + β(algo×{level})"
        evidence = (f"contrast {term} = {estimate:.3f}, SE = {se:.3f}, 95% CI "
                    f"[{cis[i][0]:.3f}, {cis[i][1]:.3f}], z = {z:.3f}, {p_text(p)}, "
                    f"{p_text(p_adj, 'p Holm–Šidák')}")
        if supported:
            verdict = f"Supported: {claim(level)} ({evidence}; alpha = {options.alpha:g})."
        elif p_adj < options.alpha and estimate < 0:
            verdict = (f"Not supported: the baseline performs better on "
                       f"{LEVEL_TITLES[level].lower()} ({evidence}).")
        else:
            verdict = (f"Not supported: no evidence at alpha = {options.alpha:g} that "
                       f"{claim(level)} ({evidence}).")
        out[key] = TestResult(
            key=key, title=f"Average speed: {LEVEL_TITLES[level]}", claim=claim(level),
            test="Wald z-test of a mixed-model contrast, Holm–Šidák", statistic_name="z",
            statistic=z, df=None, p=p, p_corrected=p_adj, supported=supported,
            verdict=verdict, estimate=estimate, estimate_name=f"contrast {term}", se=se,
            ci_low=clean_number(cis[i][0]), ci_high=clean_number(cis[i][1]),
            groups=groups_of[level], notes=tuple(notes), model=summary,
            extra={"condition": level, "n_runs": int((data["cond"] == level).sum())})
    for level in EVALUATION_LEVELS:
        if level not in usable:
            out[HYPOTHESIS_OF_LEVEL[level]] = skipped(level, _NED, summary)
    return RobustnessResult({k: out[k] for k in ("H2", "H3", "H4")}, summary)


_NED = "not enough data (needs ≥2 per condition)"


def _interaction_name(names: list[str], level: str) -> str:
    for name in names:
        if ":" in name and "algo" in name and name.endswith(f"[T.{level}]"):
            return name
    raise KeyError(f"no algo × {level} term among {names}")


def _named(result: Any, attribute: str) -> dict[str, float | None]:
    if result is None:
        return {}
    series = getattr(result, attribute)
    return {str(k): clean_number(v) for k, v in series.items()}


def _variance_components(result: Any, names: list[str]) -> dict[str, float | None]:
    if result is None:
        return {}
    out = {f"var({name})": clean_number(v)
           for name, v in zip(names, np.atleast_1d(result.vcomp), strict=False)}
    out["var(residual)"] = clean_number(result.scale)
    return out


def improvement(trials: pd.DataFrame, analysed_ids: frozenset[int],
                options: AnalysisOptions) -> dict[str, TestResult]:
    """Per condition: does the nominal average speed rise with the trial index?"""
    chosen = trials[trials["participant_id"].isin(analysed_ids)].dropna(subset=["nominal_eas"])
    return {condition: _improvement_of(chosen[chosen["condition"] == condition], condition,
                                       options)
            for condition in ("interpret", "baseline")}


def _improvement_of(data: pd.DataFrame, condition: str, options: AnalysisOptions) -> TestResult:
    label = GROUP_LABELS[condition]
    key = f"improvement_{condition}"
    title = f"Improvement over trials ({label})"
    claim = f"the nominal average speed of {label} policies rises with each train-and-test"
    test = "Wald z-test of the trial slope in a mixed model"
    groups = {condition: GroupStats.of(data["nominal_eas"])}
    n_people = int(data["participant_id"].nunique())
    if n_people < MIN_PER_CONDITION or data["trial_index"].nunique() < 2:
        why = (_NED if n_people < MIN_PER_CONDITION
               else "not enough data (needs at least two different trial indices)")
        return not_enough_data(key, title, claim, test, "z", groups, why=why,
                               estimate_name="slope per trial")
    frame = data[["participant_id", "trial_index", "nominal_eas"]].astype("float64")
    model = smf.mixedlm(IMPROVEMENT_FORMULA, frame, groups=frame["participant_id"])
    fit = _fit(model)
    result = fit.result
    summary = MixedModelSummary(
        formula=IMPROVEMENT_FORMULA, random_effects=IMPROVEMENT_RANDOM, n_obs=len(frame),
        n_participants=n_people,
        converged=bool(result.converged) if result is not None else None,
        seconds=round(fit.seconds, 3), cpu_seconds=round(fit.cpu_seconds, 3),
        warnings=fit.warnings, error=fit.error,
        fixed_effects=_named(result, "fe_params"),
        variance_components=(
            {"var(participant)": clean_number(np.asarray(result.cov_re)[0, 0]),
             "var(residual)": clean_number(result.scale)}
            if result is not None else {}))
    if result is None:
        return not_enough_data(key, title, claim, test, "z", groups, model=summary,
                               why=f"the mixed model could not be fitted ({fit.error})",
                               estimate_name="slope per trial")
    names = list(result.fe_params.index)
    row = np.zeros((1, len(names)))
    row[0, names.index("trial_index")] = 1.0
    contrast = result.t_test(row)
    estimate = clean_number(np.ravel(contrast.effect)[0])
    se = clean_number(np.ravel(contrast.sd)[0])
    z = clean_number(np.ravel(contrast.tvalue)[0])
    p = clean_number(np.ravel(contrast.pvalue)[0])
    low, high = (clean_number(v) for v in np.ravel(contrast.conf_int(alpha=1.0 - CI_LEVEL)))
    notes = list(fit.warnings)
    if not summary.converged:
        notes.insert(0, "the mixed model did not converge: the estimate is not reliable")
    if p is None or estimate is None:
        return not_enough_data(key, title, claim, test, "z", groups, model=summary,
                               why="the slope's standard error could not be estimated",
                               notes=tuple(notes), estimate_name="slope per trial")
    supported = bool(summary.converged) and p < options.alpha and estimate > 0
    evidence = (f"slope β1 = {estimate:.3f} per trial, SE = {se:.3f}, 95% CI "
                f"[{low:.3f}, {high:.3f}], z = {z:.3f}, {p_text(p)}; "
                f"{len(frame)} policies of {n_people} participants")
    if supported:
        verdict = f"Supported: {claim} ({evidence})."
    elif p < options.alpha and estimate < 0:
        verdict = (f"Not supported: the nominal average speed of {label} policies falls with "
                   f"each train-and-test ({evidence}).")
    else:
        verdict = (f"Not supported: no evidence at alpha = {options.alpha:g} that {claim} "
                   f"({evidence}).")
    return TestResult(
        key=key, title=title, claim=claim, test=test, statistic_name="z", statistic=z, df=None,
        p=p, supported=supported, verdict=verdict, estimate=estimate,
        estimate_name="slope per trial", se=se, ci_low=low, ci_high=high, groups=groups,
        notes=tuple(notes), model=summary,
        extra={"n_policies": len(frame), "max_trial": int(frame["trial_index"].max())})
