"""The report's figures, drawn like the paper's, as base64 PNGs for embedding in HTML.

Matplotlib's object API with the Agg canvas (no pyplot, no global backend): each function
builds its own `Figure`, so this is safe in a server thread. A figure without data to draw is
returned with `png` None and a note saying why.
"""

from __future__ import annotations

import base64
import io
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal, cast

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from scipy import stats

from interpretrt.analysis.mixed_models import EVALUATION_LEVELS

ALGORITHM_LABELS = {"baseline": "IL with MLP", "interpret": "InterPReT (Ours)"}
COLORS = {"baseline": "#1f77b4", "interpret": "#ff7f0e"}
LEVEL_LABELS = {"unseen": "Unseen Track", "edge": "Seen Track,\nEdge Case Starts",
                "noisy": "Seen Track,\nNoisy"}
ORDER = ("baseline", "interpret")  # top to bottom in the horizontal plots, as in the paper
DPI = 100
MIN_FOR_BAND = 3  # participants at a trial before its mean gets a confidence band


@dataclass(frozen=True)
class ReportFigure:
    title: str
    caption: str
    png: str | None  # base64 of a PNG, or None when there was nothing to draw
    note: str = ""


def _png(figure: Figure) -> str:
    FigureCanvasAgg(figure)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=DPI, bbox_inches="tight")
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def _values(people: pd.DataFrame, condition: str, column: str) -> np.ndarray:
    chosen = people.loc[people["condition"] == condition, column]
    numbers: np.ndarray = pd.to_numeric(chosen, errors="coerce").dropna().to_numpy(
        dtype="float64")
    return numbers


def _box_strip(rows: Sequence[tuple[str, str, np.ndarray]], xlabel: str, ylabel: str,
               title: str, height: float, seed: int = 0) -> str:
    """Horizontal boxes, one per row (label, condition, values), the points jittered on top;
    the first row is drawn at the top."""
    figure = Figure(figsize=(7.0, height))
    ax = figure.subplots()
    rng = np.random.default_rng(seed)
    positions = np.arange(len(rows), 0, -1, dtype="float64")
    for position, (_, condition, values) in zip(positions, rows, strict=True):
        if values.size == 0:
            continue
        box = ax.boxplot([values], positions=[position], orientation="horizontal",
                         widths=0.55, patch_artist=True, showfliers=True)
        for patch in box["boxes"]:
            patch.set(facecolor=COLORS[condition], alpha=0.45, edgecolor="black")
        for median in box["medians"]:
            median.set(color="black")
        jitter = rng.uniform(-0.12, 0.12, values.size)
        ax.scatter(values, position + jitter, s=14, color=COLORS[condition],
                   edgecolor="black", linewidth=0.4, zorder=3)
    ax.set_yticks(positions, [label for label, _, _ in rows])
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(axis="x", alpha=0.3)
    return _png(figure)


def per_condition_box(people: pd.DataFrame, column: str, xlabel: str, title: str,
                      caption: str) -> ReportFigure:
    rows = [(ALGORITHM_LABELS[c], c, _values(people, c, column)) for c in ORDER]
    if all(values.size == 0 for _, _, values in rows):
        return ReportFigure(title, caption, None, f"no values of {column} to plot")
    return ReportFigure(title, caption, _box_strip(rows, xlabel, "algorithm", title, 2.6))


def perception_boxes(people: pd.DataFrame) -> ReportFigure:
    title = "Users' expectation for the trained AI"
    caption = ("Compared to your own performance, how well do you expect the agent to perform "
               "on the seen track and on other tracks (1 = much worse, 7 = much better)?")
    rows = []
    for column, where in (("perception_seen", "seen"), ("perception_unseen", "unseen")):
        for condition in ORDER:
            label = f"{ALGORITHM_LABELS[condition]}, {where} track"
            rows.append((label, condition, _values(people, condition, column)))
    if all(values.size == 0 for _, _, values in rows):
        return ReportFigure(title, caption, None, "no perception ratings to plot")
    png = _box_strip(rows, "Rating (1-7 Likert)", "", "Compared to your own performance, how "
                     "well do you expect the agent to perform?", 3.6)
    return ReportFigure(title, caption, png)


def evaluation_violins(frame: pd.DataFrame) -> ReportFigure:
    """Split violins of the average speed per run: baseline left, InterPReT right."""
    title = "Average speed per run across evaluation conditions"
    caption = ("Every evaluation run of every analysed participant's submitted policy; the "
               "two noise levels are pooled. Lines mark the quartiles.")
    if frame.empty:
        return ReportFigure(title, caption, None, "no evaluation runs to plot")
    figure = Figure(figsize=(7.5, 4.2))
    ax = figure.subplots()
    for position, level in enumerate(EVALUATION_LEVELS):
        sides: tuple[tuple[str, Literal["low", "high"]], ...] = (("baseline", "low"),
                                                                 ("interpret", "high"))
        for condition, side in sides:
            values = frame.loc[(frame["cond"] == level) & (frame["condition"] == condition),
                               "eas"].to_numpy(dtype="float64")
            if values.size == 0:
                continue
            offset = -0.2 if side == "low" else 0.2
            if values.size >= 2 and np.ptp(values) > 0:
                parts = ax.violinplot([values], positions=[position], side=side, widths=0.8,
                                      showextrema=False, quantiles=[[0.25, 0.5, 0.75]])
                # matplotlib types every value of the dict as a Collection; "bodies" is a list.
                for body in cast("list[Any]", parts["bodies"]):
                    body.set(facecolor=COLORS[condition], edgecolor="black", alpha=0.6)
                parts["cquantiles"].set(color="black", linewidth=0.8)
            else:
                ax.scatter(np.full(values.size, position + offset), values,
                           color=COLORS[condition], edgecolor="black", zorder=3)
    for condition in ORDER:
        ax.scatter([], [], color=COLORS[condition], marker="s", label=ALGORITHM_LABELS[condition])
    ax.set_xticks(range(len(EVALUATION_LEVELS)), [LEVEL_LABELS[lv] for lv in EVALUATION_LEVELS])
    ax.set_xlabel("condition")
    ax.set_ylabel("average speed")
    ax.set_title(title)
    ax.legend(loc="upper right", frameon=False)
    ax.grid(axis="y", alpha=0.3)
    return ReportFigure(title, caption, _png(figure))


def trials_trend(trials: pd.DataFrame) -> ReportFigure:
    """Average speed over trials: one thin line per participant, the mean and its 95% CI."""
    title = "Performance over the train-and-test trials"
    caption = ("Nominal average speed of every policy a participant trained, by trial; thin "
               "lines are participants, the thick line is the mean, the band its 95% "
               "confidence interval (t distribution, drawn where at least "
               f"{MIN_FOR_BAND} participants reached that trial).")
    data = trials.dropna(subset=["nominal_eas"])
    if data.empty:
        return ReportFigure(title, caption, None, "no trials to plot")
    figure = Figure(figsize=(9.0, 3.8))
    axes = figure.subplots(1, 2, sharey=True)
    low_y, high_y = float(data["nominal_eas"].min()), float(data["nominal_eas"].max())
    for ax, condition in zip(axes, ("interpret", "baseline"), strict=True):
        rows = data[data["condition"] == condition]
        for _, person in rows.groupby("participant_id"):
            person = person.sort_values("trial_index")
            ax.plot(person["trial_index"], person["nominal_eas"], color=COLORS[condition],
                    alpha=0.25, linewidth=0.8)
        by_trial = rows.groupby("trial_index")["nominal_eas"]
        summary = pd.DataFrame({"mean": by_trial.mean(), "n": by_trial.size(),
                                "sem": by_trial.sem()})
        if not summary.empty:
            ax.plot(summary.index, summary["mean"], color=COLORS[condition], linewidth=2.2,
                    label="mean")
            banded = summary[(summary["n"] >= MIN_FOR_BAND) & summary["sem"].gt(0)]
            if not banded.empty:
                low, high = stats.t.interval(0.95, banded["n"] - 1, loc=banded["mean"],
                                             scale=banded["sem"])
                ax.fill_between(banded.index, low, high, color=COLORS[condition], alpha=0.25,
                                label="95% CI")
            ax.legend(loc="lower right", frameon=False)
        ax.set_title(ALGORITHM_LABELS[condition])
        ax.set_xlabel("trial ID")
        ax.set_ylim(max(0.0, low_y - 5.0), high_y + 5.0)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("average speed")
    return ReportFigure(title, caption, _png(figure))


def all_figures(people: pd.DataFrame, evaluation: pd.DataFrame,
                trials: pd.DataFrame) -> list[ReportFigure]:
    return [
        per_condition_box(people, "nominal_eas", "average speed",
                          "Average speed in nominal condition",
                          "Nominal average speed of each analysed participant's submitted "
                          "policy (seen track, nominal start)."),
        per_condition_box(people, "demo_steps", "number of demonstration steps",
                          "Number of demonstrations used",
                          "Steps in the demonstrations the submitted policy was trained on."),
        evaluation_violins(evaluation),
        perception_boxes(people),
        per_condition_box(people, "sus_sum", "system usability scale (0-40)",
                          "Users' rating on system usability",
                          "SUS: the sum of the ten items, each scored 0–4."),
        per_condition_box(people, "completion_minutes", "completion time (minutes)",
                          "Time to complete the study", "Minutes from start to submission."),
        trials_trend(trials),
    ]
