"""The study's statistical analysis: the paper's tests, figures and report, from tidy data.

    load_study_data(path)           participants.csv, evaluation_runs.csv, trials.csv
                                    from a directory or a .zip -> StudyData
    run_analysis(data, out_dir)     every test -> report.html + results.csv, AnalysisResult
    simulate_tidy_study(seed, ...)  a made-up study with planted effects, for checking

Modules: study_data (loading and checks), exclusion (who is analysed), comparisons (Welch,
TOST, Mann–Whitney, non-inferiority), mixed_models (H2–H4 and improvement over trials),
figures, report (HTML and CSV), pipeline (run_analysis), results (the result types), options,
synthetic, errors. docs/analysis.md describes every test and its defaults.

The names below are imported on first use, so `import interpretrt.analysis.options` (the CLI's
defaults) does not pull in pandas, scipy, statsmodels and matplotlib.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_HOMES = {
    "AnalysisInputError": "errors",
    "AnalysisOptions": "options",
    "AnalysisResult": "results", "GroupStats": "results", "MixedModelSummary": "results",
    "TestResult": "results",
    "Exclusion": "exclusion", "ExclusionOutcome": "exclusion", "apply_exclusions": "exclusion",
    "StudyAnalysis": "pipeline", "analyse": "pipeline", "run_analysis": "pipeline",
    "StudyData": "study_data", "load_study_data": "study_data",
    "PlantedEffects": "synthetic", "simulate_tidy_study": "synthetic",
}
__all__ = [
    "AnalysisInputError", "AnalysisOptions", "AnalysisResult", "Exclusion", "ExclusionOutcome",
    "GroupStats", "MixedModelSummary", "PlantedEffects", "StudyAnalysis", "StudyData",
    "TestResult", "analyse", "apply_exclusions", "load_study_data", "run_analysis",
    "simulate_tidy_study",
]

if TYPE_CHECKING:
    from interpretrt.analysis.errors import AnalysisInputError
    from interpretrt.analysis.exclusion import Exclusion, ExclusionOutcome, apply_exclusions
    from interpretrt.analysis.options import AnalysisOptions
    from interpretrt.analysis.pipeline import StudyAnalysis, analyse, run_analysis
    from interpretrt.analysis.results import (
        AnalysisResult,
        GroupStats,
        MixedModelSummary,
        TestResult,
    )
    from interpretrt.analysis.study_data import StudyData, load_study_data
    from interpretrt.analysis.synthetic import PlantedEffects, simulate_tidy_study


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{home}"), name)
    globals()[name] = value
    return value
