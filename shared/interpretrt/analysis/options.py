"""The analysis's settings: significance level, the outlier rule, the TOST bound, the SUS margin.

Defaults follow the paper. The SUS non-inferiority margin is not printed there; 2.1 points on the
0–40 sum is the round value nearest the 2.123 that reproduces its one-sided p of 0.0235 (see
docs/analysis.md).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

DEFAULT_ALPHA = 0.05
DEFAULT_OUTLIER_SD = 3.0
DEFAULT_TOST_BOUND = 9.0
DEFAULT_SUS_MARGIN = 2.1


@dataclass(frozen=True)
class AnalysisOptions:
    """What every test is judged by.

    alpha: significance level of every test (and of the Holm–Šidák family H2–H4).
    outlier_sd: a complete participant whose nominal average speed lies more than this many
        standard deviations from the pooled mean of all complete participants is excluded.
    tost_bound: the equivalence bounds ±tost_bound (average-speed units) of the nominal TOST.
    sus_margin: the non-inferiority margin of H6, in points of the 0–40 SUS sum.
    """

    alpha: float = DEFAULT_ALPHA
    outlier_sd: float = DEFAULT_OUTLIER_SD
    tost_bound: float = DEFAULT_TOST_BOUND
    sus_margin: float = DEFAULT_SUS_MARGIN

    def __post_init__(self) -> None:
        if not 0.0 < self.alpha < 1.0:
            raise ValueError(f"alpha must lie strictly between 0 and 1, not {self.alpha}")
        if not self.outlier_sd > 0.0:
            raise ValueError(f"the outlier threshold must be positive, not {self.outlier_sd}")
        if not self.tost_bound > 0.0:
            raise ValueError(f"the TOST bound must be positive, not {self.tost_bound}")
        if not self.sus_margin >= 0.0:
            raise ValueError(f"the SUS margin must be zero or positive, not {self.sus_margin}")

    def to_dict(self) -> dict[str, float]:
        return asdict(self)
