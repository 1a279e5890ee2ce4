"""What the analysis returns: one `TestResult` per test, gathered in an `AnalysisResult`.

Every number is a plain float (or None when the test could not run); `to_dict()` gives the
JSON-ready form, with NaN and infinities turned into None.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

NOT_ENOUGH_DATA = "not enough data (needs ≥2 per condition)"
GROUP_LABELS = {"interpret": "InterPReT", "baseline": "baseline"}


def clean_number(value: Any) -> float | None:
    """A finite float, or None for missing, NaN and infinite values."""
    if value is None:
        return None
    try:
        number = float(value)
    except (TypeError, ValueError):
        return None
    return number if math.isfinite(number) else None


def json_object(value: Mapping[str, Any]) -> dict[str, Any]:
    """`json_ready` of a mapping, typed as the dict it gives."""
    return {str(k): json_ready(v) for k, v in value.items()}


def json_ready(value: Any) -> Any:
    """Numpy scalars to Python numbers, non-finite floats to None, containers recursively."""
    if isinstance(value, Mapping):
        return {str(k): json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return clean_number(value)
    return value


@dataclass(frozen=True)
class GroupStats:
    """n, mean, SD (ddof 1) and median of one condition's non-empty values."""

    n: int
    mean: float | None
    sd: float | None
    median: float | None

    @classmethod
    def of(cls, values: pd.Series | np.ndarray) -> GroupStats:
        series = pd.Series(np.asarray(values, dtype="float64")).dropna()
        return cls(n=int(series.size), mean=clean_number(series.mean()),
                   sd=clean_number(series.std(ddof=1)), median=clean_number(series.median()))

    def describe(self) -> str:
        if self.n == 0 or self.mean is None:
            return f"n = {self.n}"
        sd = f", SD = {self.sd:.3f}" if self.sd is not None else ""
        return f"n = {self.n}, M = {self.mean:.3f}{sd}"


@dataclass(frozen=True)
class MixedModelSummary:
    """How a mixed model went: its formula and size, the fit's time, warnings and estimates."""

    formula: str
    random_effects: str
    n_obs: int
    n_participants: int
    n_tracks: int | None = None
    converged: bool | None = None
    seconds: float | None = None  # wall-clock time of the fit
    cpu_seconds: float | None = None  # CPU time of this process during the fit
    warnings: tuple[str, ...] = ()
    error: str | None = None
    fixed_effects: Mapping[str, float | None] = field(default_factory=dict)
    variance_components: Mapping[str, float | None] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return json_object({
            "formula": self.formula, "random_effects": self.random_effects,
            "n_obs": self.n_obs, "n_participants": self.n_participants,
            "n_tracks": self.n_tracks, "converged": self.converged, "seconds": self.seconds,
            "cpu_seconds": self.cpu_seconds,
            "warnings": list(self.warnings), "error": self.error,
            "fixed_effects": dict(self.fixed_effects),
            "variance_components": dict(self.variance_components),
        })


@dataclass(frozen=True)
class TestResult:
    """One statistical test: what it claims, its statistic, p-value, groups and verdict.

    `statistic`, `df` and `p` are None when the test could not run (see `notes`). `estimate` is
    the effect the test is about: InterPReT − baseline for comparisons, the model contrast for
    H2–H4, the slope for the improvement model. `supported` is True only when the test ran, its
    p-value (corrected, where there is a correction) is below alpha and the effect points the
    way the claim says.
    """

    key: str
    title: str
    claim: str
    test: str
    statistic_name: str
    statistic: float | None
    df: float | None
    p: float | None
    supported: bool
    verdict: str
    p_corrected: float | None = None
    alternative: str = "two-sided"
    estimate: float | None = None
    estimate_name: str = "difference (InterPReT − baseline)"
    se: float | None = None
    ci_low: float | None = None
    ci_high: float | None = None
    groups: Mapping[str, GroupStats] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    extra: Mapping[str, float | str | None] = field(default_factory=dict)
    model: MixedModelSummary | None = None

    @property
    def ran(self) -> bool:
        return self.p is not None

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "key": self.key, "title": self.title, "claim": self.claim, "test": self.test,
            "statistic_name": self.statistic_name, "statistic": self.statistic, "df": self.df,
            "p": self.p, "p_corrected": self.p_corrected, "alternative": self.alternative,
            "estimate": self.estimate, "estimate_name": self.estimate_name, "se": self.se,
            "ci_low": self.ci_low, "ci_high": self.ci_high, "supported": self.supported,
            "verdict": self.verdict, "notes": list(self.notes), "extra": dict(self.extra),
            "groups": {name: vars(stats) for name, stats in self.groups.items()},
        }
        for name, stats in self.groups.items():
            out[f"mean_{name}"] = stats.mean
            out[f"sd_{name}"] = stats.sd
            out[f"n_{name}"] = stats.n
        if self.model is not None:
            out["model"] = self.model.to_dict()
        return json_object(out)

    def csv_row(self) -> dict[str, Any]:
        row: dict[str, Any] = {
            "key": self.key, "title": self.title, "test": self.test,
            "statistic_name": self.statistic_name, "statistic": self.statistic, "df": self.df,
            "p": self.p, "p_corrected": self.p_corrected, "alternative": self.alternative,
            "estimate": self.estimate, "se": self.se, "ci_low": self.ci_low,
            "ci_high": self.ci_high,
        }
        for name in GROUP_LABELS:
            stats = self.groups.get(name)
            row[f"n_{name}"] = stats.n if stats else None
            row[f"mean_{name}"] = stats.mean if stats else None
            row[f"sd_{name}"] = stats.sd if stats else None
            row[f"median_{name}"] = stats.median if stats else None
        row.update({"supported": self.supported, "verdict": self.verdict,
                    "notes": " | ".join(self.notes)})
        return json_object(row)


def not_enough_data(key: str, title: str, claim: str, test: str, statistic_name: str,
                    groups: Mapping[str, GroupStats], *, why: str = NOT_ENOUGH_DATA,
                    **kwargs: Any) -> TestResult:
    """The result of a test that could not run: no statistic, no p, not supported."""
    counts = ", ".join(f"{GROUP_LABELS.get(k, k)} n = {v.n}" for k, v in groups.items())
    verdict = f"{title}: {why}" + (f"; have {counts}." if counts else ".")
    return TestResult(key=key, title=title, claim=claim, test=test,
                      statistic_name=statistic_name, statistic=None, df=None, p=None,
                      supported=False, verdict=verdict, groups=groups,
                      notes=(why, *kwargs.pop("notes", ())), **kwargs)


def format_p(p: float | None) -> str:
    if p is None:
        return "—"
    return "< 0.001" if p < 0.001 else f"{p:.4f}"


def p_text(p: float | None, name: str = "p") -> str:
    """"p = 0.0340", "p < 0.001" or "p = —"."""
    if p is None:
        return f"{name} = —"
    return f"{name} < 0.001" if p < 0.001 else f"{name} = {p:.4f}"


def format_stat(result: TestResult) -> str:
    if result.statistic is None:
        return "—"
    df = f"({result.df:.2f})" if result.df is not None else ""
    digits = 1 if result.statistic_name == "U" else 3
    return f"{result.statistic_name}{df} = {result.statistic:.{digits}f}"


@dataclass(frozen=True)
class AnalysisResult:
    """Everything `run_analysis` found, and where it wrote the report and the CSV."""

    title: str
    options: Mapping[str, float]
    participants: Mapping[str, Mapping[str, int]]
    excluded: tuple[Mapping[str, Any], ...]
    pooled_nominal: Mapping[str, float | None]
    hypotheses: Mapping[str, TestResult]
    nominal: Mapping[str, TestResult]
    improvement: Mapping[str, TestResult]
    secondary: Mapping[str, TestResult]
    robustness_model: MixedModelSummary | None
    report: str
    results_csv: str

    def all_tests(self) -> list[TestResult]:
        """Every test once, in the report's order."""
        ordered = [*self.nominal.values(), *self.hypotheses.values(), *self.secondary.values(),
                   *self.improvement.values()]
        return ordered

    def to_dict(self) -> dict[str, Any]:
        hypotheses = {key: result.to_dict() for key, result in self.hypotheses.items()}
        if "H5" in hypotheses and "perception_unseen" in self.secondary:
            hypotheses["H5"]["secondary"] = self.secondary["perception_unseen"].to_dict()
        return json_object({
            "title": self.title,
            "participants": dict(self.participants),
            "excluded": [dict(e) for e in self.excluded],
            "pooled_nominal": dict(self.pooled_nominal),
            "hypotheses": hypotheses,
            "nominal": {key: result.to_dict() for key, result in self.nominal.items()},
            "improvement": {key: result.to_dict() for key, result in self.improvement.items()},
            "secondary": {key: result.to_dict() for key, result in self.secondary.items()},
            "robustness_model": (self.robustness_model.to_dict()
                                 if self.robustness_model else None),
            "options": dict(self.options),
            "report": self.report,
            "results_csv": self.results_csv,
        })

    def to_json(self, indent: int | None = None) -> str:
        return json.dumps(self.to_dict(), indent=indent, ensure_ascii=False, allow_nan=False)
