"""Shared builders for the analysis tests: exact-moment samples and small synthetic studies."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from interpretrt.analysis import PlantedEffects, StudyData, simulate_tidy_study
from interpretrt.analysis.study_data import PARTICIPANT_COLUMNS, RUN_COLUMNS, TRIAL_COLUMNS

# A suite small enough for fast tests: 2 unseen tracks x 5 starts, 5 edge starts, 2 noise runs.
SMALL_SUITE = {"n_unseen_tracks": 2, "starts_per_track": 5, "edge_starts": 5}


def exact_sample(seed: int, n: int, mean: float, sd: float) -> np.ndarray:
    """n random values rescaled to have exactly this sample mean and SD (ddof 1)."""
    x = np.random.default_rng(seed).normal(size=n)
    return mean + sd * (x - x.mean()) / x.std(ddof=1)


def people_frame(column_values: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> pd.DataFrame:
    """A complete participants table whose columns hold (InterPReT values, baseline values)."""
    n_i = len(next(iter(column_values.values()))[0])
    n_b = len(next(iter(column_values.values()))[1])
    frame = pd.DataFrame({
        "participant_id": np.arange(1, n_i + n_b + 1),
        "condition": ["interpret"] * n_i + ["baseline"] * n_b,
        "status": "complete",
    })
    for column, (interpret, baseline) in column_values.items():
        frame[column] = np.concatenate([interpret, baseline])
    return frame.reindex(columns=[c.name for c in PARTICIPANT_COLUMNS])


def small_study(seed: int = 0, n_per_condition: int = 4,
                effects: PlantedEffects | Mapping[str, float] | None = None,
                **kwargs: object) -> StudyData:
    options = {**SMALL_SUITE, **kwargs}
    return simulate_tidy_study(seed, n_per_condition, effects, **options)


def empty_runs() -> pd.DataFrame:
    return pd.DataFrame(columns=[c.name for c in RUN_COLUMNS])


def empty_trials() -> pd.DataFrame:
    return pd.DataFrame(columns=[c.name for c in TRIAL_COLUMNS])
