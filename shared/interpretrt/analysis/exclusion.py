"""Who is analysed, and who is not and why.

Only participants with status "complete" are analysed; the withdrawn and the incomplete are
listed. Among the complete, anyone whose nominal average speed lies more than `outlier_sd`
standard deviations (ddof 1) from the mean of all complete participants — both conditions
pooled, the candidate included, as the paper did — is excluded and listed with the value, the
mean and the SD. Nobody is dropped without a line in `excluded`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from interpretrt.analysis.results import GROUP_LABELS, clean_number
from interpretrt.analysis.study_data import CONDITIONS, StudyData


@dataclass(frozen=True)
class Exclusion:
    participant_id: int
    condition: str
    kind: str  # "withdrawn", "incomplete" or "outlier"
    reason: str
    value: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"participant_id": self.participant_id, "condition": self.condition,
                "kind": self.kind, "reason": self.reason, "value": self.value}


@dataclass(frozen=True)
class ExclusionOutcome:
    """The analysed participants, everyone left out, and the pooled nominal statistics."""

    analysed: pd.DataFrame
    excluded: tuple[Exclusion, ...]
    pooled_n: int
    pooled_mean: float | None
    pooled_sd: float | None
    threshold_sd: float

    @property
    def analysed_ids(self) -> frozenset[int]:
        return frozenset(int(i) for i in self.analysed["participant_id"])

    def counts(self, participants: pd.DataFrame) -> dict[str, dict[str, int]]:
        """Per condition (and in total): analysed, excluded as outliers, withdrawn, incomplete."""
        out: dict[str, dict[str, int]] = {}
        for condition in (*CONDITIONS, "total"):
            def count(kind: str, condition: str = condition) -> int:
                return sum(1 for e in self.excluded
                           if e.kind == kind and condition in (e.condition, "total"))
            mask = (participants["condition"] == condition) if condition != "total" else None
            analysed = self.analysed if mask is None else self.analysed[
                self.analysed["condition"] == condition]
            out[condition] = {
                "enrolled": int(len(participants) if mask is None else mask.sum()),
                "analysed": int(len(analysed)),
                "excluded": count("outlier"),
                "withdrawn": count("withdrawn"),
                "incomplete": count("incomplete"),
            }
        return out

    def pooled(self) -> dict[str, float | None]:
        return {"n": self.pooled_n, "mean": self.pooled_mean, "sd": self.pooled_sd,
                "threshold_sd": self.threshold_sd}


def apply_exclusions(data: StudyData, outlier_sd: float = 3.0) -> ExclusionOutcome:
    """Split the participants into analysed and excluded (with the reason for each)."""
    people = data.participants
    excluded: list[Exclusion] = []
    for row in people[people["status"] != "complete"].itertuples(index=False):
        status = str(row.status)
        reason = ("withdrew from the study" if status == "withdrawn"
                  else "did not finish the study (status incomplete)")
        excluded.append(Exclusion(int(row.participant_id), str(row.condition), status, reason))
    complete = people[people["status"] == "complete"]
    nominal = complete["nominal_eas"].dropna()
    mean = sd = None
    outliers: set[int] = set()
    if len(nominal) >= 3:
        mean = clean_number(nominal.mean())
        sd = clean_number(nominal.std(ddof=1))
        if sd is not None and sd > 0:
            z = pd.Series(stats.zscore(nominal.to_numpy(), ddof=1), index=nominal.index)
            for index in z.index[np.abs(z.to_numpy()) > outlier_sd]:
                row = complete.loc[index]
                value = float(row["nominal_eas"])
                label = GROUP_LABELS[str(row["condition"])]
                reason = (f"nominal average speed {value:.3f} lies {abs(z[index]):.2f} SD from "
                          f"the mean of all complete participants (N = {len(nominal)}, "
                          f"M = {mean:.3f}, SD = {sd:.3f}); the limit is {outlier_sd:g} SD "
                          f"({label})")
                excluded.append(Exclusion(int(row["participant_id"]), str(row["condition"]),
                                          "outlier", reason, value))
                outliers.add(index)
    analysed = complete.drop(index=sorted(outliers)).reset_index(drop=True)
    return ExclusionOutcome(analysed=analysed, excluded=tuple(excluded), pooled_n=len(nominal),
                            pooled_mean=mean, pooled_sd=sd, threshold_sd=outlier_sd)
