"""How sure a structure-vs-MLP difference is: bootstrap intervals over the suite's runs.

The quick profile has 4 unseen runs, 3 edge starts and 1 run per noise level; the paper's has
470, 46 and 1 per level. Whether "structured minus MLP >= 8" holds can be read off a handful of
runs only when the runs agree, so next to each difference the benchmark reports a 95% bootstrap
interval (each model's runs resampled on their own, seeded) and says whether the runs settle the
bar either way. A group of fewer than 2 runs has no spread to resample: its interval is None.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

RESAMPLES = 4000
SEED = 0
#: The robustness conditions and the suite conditions each averages (noise: both levels).
GROUPS = {"unseen": ("unseen",), "edge": ("edge",), "noise": ("noise_low", "noise_high")}


def _resampled_means(runs: Sequence[float], rng: np.random.Generator) -> np.ndarray:
    values = np.asarray(runs, dtype=np.float64)
    picks = rng.integers(0, len(values), size=(RESAMPLES, len(values)))
    means: np.ndarray = values[picks].mean(axis=1)
    return means


def difference_interval(structured: Sequence[Sequence[float]], mlp: Sequence[Sequence[float]],
                        rng: np.random.Generator) -> list[float] | None:
    """95% interval of mean(structured) - mean(mlp), each a mean over its condition groups."""
    if any(len(runs) < 2 for runs in (*structured, *mlp)):
        return None
    diff = (np.mean([_resampled_means(runs, rng) for runs in structured], axis=0)
            - np.mean([_resampled_means(runs, rng) for runs in mlp], axis=0))
    low, high = np.percentile(diff, [2.5, 97.5])
    return [float(low), float(high)]


def bar_intervals(per_run: Mapping[str, Mapping[str, Sequence[float]]],
                  margin: float) -> dict[str, Any]:
    """Per robustness condition: the interval and whether the runs settle the margin.

    `per_run` maps model ("structured", "mlp") -> suite condition -> the runs' EAS.
    `settled` is True when the whole interval lies on one side of `margin`.
    """
    rng = np.random.default_rng(SEED)
    intervals: dict[str, list[float] | None] = {}
    settled: dict[str, bool] = {}
    for name, conditions in GROUPS.items():
        interval = difference_interval([per_run["structured"][c] for c in conditions],
                                       [per_run["mlp"][c] for c in conditions], rng)
        intervals[name] = interval
        settled[name] = interval is not None and (interval[0] >= margin or interval[1] < margin)
    return {"ci95": intervals, "settled": settled}
