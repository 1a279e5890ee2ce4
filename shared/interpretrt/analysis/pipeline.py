"""`run_analysis`: every analysis of the paper on one study, into report.html and results.csv.

The order follows the paper: who is analysed; nominal performance (Welch and TOST); H1 demo
steps; H2–H4 robustness (one mixed model); H5 perception; H6 usability; completion time;
improvement over trials. No step raises on thin data: a test that cannot run says why.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from interpretrt.analysis import comparisons, mixed_models
from interpretrt.analysis.exclusion import ExclusionOutcome, apply_exclusions
from interpretrt.analysis.figures import ReportFigure, all_figures
from interpretrt.analysis.options import AnalysisOptions
from interpretrt.analysis.report import render_report, write_results_csv
from interpretrt.analysis.results import AnalysisResult, MixedModelSummary, TestResult
from interpretrt.analysis.study_data import StudyData

DEFAULT_TITLE = "InterPReT study analysis"
REPORT_FILE = "report.html"
RESULTS_FILE = "results.csv"


@dataclass(frozen=True)
class StudyAnalysis:
    """Every test's result, before anything is written."""

    exclusion: ExclusionOutcome
    nominal: Mapping[str, TestResult]
    hypotheses: Mapping[str, TestResult]
    secondary: Mapping[str, TestResult]
    improvement: Mapping[str, TestResult]
    robustness_model: MixedModelSummary | None


def analyse(data: StudyData, options: AnalysisOptions | None = None) -> StudyAnalysis:
    """Run every test on the analysed participants; writes nothing."""
    options = options or AnalysisOptions()
    exclusion = apply_exclusions(data, options.outlier_sd)
    people = exclusion.analysed
    ids = exclusion.analysed_ids
    robustness = mixed_models.robustness(data.evaluation_runs, ids, options)
    perception = comparisons.perception(people, options)
    return StudyAnalysis(
        exclusion=exclusion,
        nominal=comparisons.nominal_performance(people, options),
        hypotheses={
            "H1": comparisons.demonstration_steps(people, options),
            **robustness.contrasts,
            "H5": perception["seen"],
            "H6": comparisons.usability(people, options),
        },
        secondary={"perception_unseen": perception["unseen"],
                   "completion_time": comparisons.completion_time(people, options)},
        improvement=mixed_models.improvement(data.trials, ids, options),
        robustness_model=robustness.model,
    )


def run_analysis(data: StudyData, out_dir: str | Path, options: AnalysisOptions | None = None,
                 *, title: str = DEFAULT_TITLE, source: str | None = None) -> AnalysisResult:
    """Analyse a study and write out_dir/report.html and out_dir/results.csv."""
    options = options or AnalysisOptions()
    found = analyse(data, options)
    exclusion = found.exclusion
    out = Path(out_dir).resolve()
    out.mkdir(parents=True, exist_ok=True)
    report_path, csv_path = out / REPORT_FILE, out / RESULTS_FILE
    result = AnalysisResult(
        title=title, options=options.to_dict(),
        participants=exclusion.counts(data.participants),
        excluded=tuple(e.to_dict() for e in exclusion.excluded),
        pooled_nominal=exclusion.pooled(), hypotheses=found.hypotheses, nominal=found.nominal,
        improvement=found.improvement, secondary=found.secondary,
        robustness_model=found.robustness_model, report=str(report_path),
        results_csv=str(csv_path))
    write_results_csv(result.all_tests(), csv_path)
    figures = _figures(data, exclusion)
    report_path.write_text(render_report(
        title=title, source=source, options=result.options, counts=result.participants,
        excluded=exclusion.excluded, pooled=result.pooled_nominal, nominal=result.nominal,
        hypotheses=result.hypotheses, secondary=result.secondary,
        improvement=result.improvement, robustness_model=result.robustness_model,
        figures=figures), encoding="utf-8")
    return result


def _figures(data: StudyData, exclusion: ExclusionOutcome) -> list[ReportFigure]:
    ids = exclusion.analysed_ids
    evaluation = mixed_models.evaluation_frame(data.evaluation_runs, ids)
    trials = data.trials[data.trials["participant_id"].isin(ids)]
    try:
        return all_figures(exclusion.analysed, evaluation, trials)
    except Exception as exc:  # a figure that cannot be drawn must not lose the results
        return [ReportFigure("Figures", "", None, f"the figures could not be drawn: "
                                                  f"{type(exc).__name__}: {exc}")]
