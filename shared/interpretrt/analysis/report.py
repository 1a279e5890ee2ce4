"""The two files an analysis writes: report.html (self-contained) and results.csv.

The HTML has no external resources: the figures are embedded as base64 PNGs and the style is
inline. Every piece of text that is not our own markup goes through `html.escape`, whether it
comes from the data, the options or the title.
"""

from __future__ import annotations

import html
from collections.abc import Iterable, Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd

from interpretrt.analysis.exclusion import Exclusion
from interpretrt.analysis.figures import ReportFigure
from interpretrt.analysis.results import (
    GroupStats,
    MixedModelSummary,
    TestResult,
    format_p,
    format_stat,
)

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2rem auto; max-width: 78rem; color: #222;
       line-height: 1.4; padding: 0 1rem; }
table { border-collapse: collapse; margin: 0.8rem 0 1.6rem; font-size: 0.9rem; }
th, td { border: 1px solid #ccc; padding: 0.3rem 0.55rem; text-align: left;
         vertical-align: top; }
th { background: #f2f2f2; }
td.num { text-align: right; font-variant-numeric: tabular-nums; white-space: nowrap; }
.yes { color: #1a7f37; font-weight: 600; }
.no { color: #a40e26; font-weight: 600; }
figure { margin: 1rem 0 2rem; }
figcaption { font-size: 0.85rem; color: #555; max-width: 48rem; }
.note { color: #8a6100; }
ul.verdicts li { margin-bottom: 0.4rem; }
"""


def _e(value: Any) -> str:
    return html.escape("" if value is None else str(value), quote=True)


def _num(value: float | None, digits: int = 3) -> str:
    return "—" if value is None else f"{value:.{digits}f}"


def _group(stats: GroupStats | None) -> str:
    if stats is None:
        return "—"
    if stats.mean is None:
        return f"n = {stats.n}"
    sd = f" ({stats.sd:.3f})" if stats.sd is not None else ""
    return f"{stats.mean:.3f}{sd}, n = {stats.n}"


def _table(headers: Sequence[str], rows: Iterable[Sequence[str]],
           numeric: Sequence[int] = ()) -> str:
    """A table of already-escaped cells (callers escape; numbers need no escaping)."""
    head = "".join(f"<th>{_e(h)}</th>" for h in headers)
    body = []
    for row in rows:
        cells = "".join(f'<td class="num">{cell}</td>' if i in numeric else f"<td>{cell}</td>"
                        for i, cell in enumerate(row))
        body.append(f"<tr>{cells}</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _verdict_cell(result: TestResult) -> str:
    if result.supported:
        return '<span class="yes">supported</span>'
    if result.p is None:
        return '<span class="note">not enough data</span>'
    return '<span class="no">not supported</span>'


def _verdict_list(results: Iterable[tuple[str, TestResult]]) -> str:
    items = "".join(f"<li><strong>{_e(label)}</strong> ({_e(result.title)}): "
                    f"{_e(result.verdict)}</li>" for label, result in results)
    return f"<ul class=\"verdicts\">{items}</ul>"


def _results_table(results: Iterable[tuple[str, TestResult]]) -> str:
    rows = []
    for label, result in results:
        stat = format_stat(result)
        if result.key == "H6" and result.extra.get("t_raw") is not None:
            stat = (f"t({result.df:.2f}) = {result.extra['t_raw']:.3f} raw; "
                    f"{stat.split(' = ')[0]} = {result.statistic:.3f} with the margin")
        rows.append([
            _e(label), _e(result.title), _e(result.test), _group(result.groups.get("interpret")),
            _group(result.groups.get("baseline")), _e(stat), _e(format_p(result.p)),
            _e(format_p(result.p_corrected)), _verdict_cell(result)])
    return _table(["", "measure", "test", "InterPReT M (SD), n", "baseline M (SD), n",
                   "statistic", "p", "p corrected", "verdict"], rows, numeric=(3, 4, 6, 7))


def _contrast_table(results: Mapping[str, TestResult], what: str = "condition",
                    corrected: str = "p Holm–Šidák") -> str:
    rows = []
    for key, result in results.items():
        ci = ("—" if result.ci_low is None or result.ci_high is None
              else f"[{result.ci_low:.3f}, {result.ci_high:.3f}]")
        rows.append([_e(key), _e(result.title), _e(result.estimate_name),
                     _num(result.estimate), _num(result.se), ci, _num(result.statistic),
                     _e(format_p(result.p)), _e(format_p(result.p_corrected)),
                     '<span class="yes">yes</span>' if result.supported
                     else '<span class="no">no</span>'])
    return _table(["", what, "contrast", "estimate", "SE", "95% CI", "z", "p", corrected,
                   "supported"], rows, numeric=(3, 4, 5, 6, 7, 8))


def _model_block(model: MixedModelSummary | None) -> str:
    if model is None:
        return '<p class="note">The mixed model was not fitted (not enough data).</p>'
    parts = [f"<p>Formula <code>{_e(model.formula)}</code>, {_e(model.random_effects)}; "
             f"{model.n_obs} runs of {model.n_participants} participants"
             + (f" on {model.n_tracks} tracks" if model.n_tracks is not None else "")
             + (f"; fitted in {model.seconds:.2f} s" if model.seconds is not None else "")
             + (f" ({model.cpu_seconds:.2f} s CPU)" if model.cpu_seconds is not None else "")
             + f"; converged: {_e(model.converged)}.</p>"]
    if model.error:
        parts.append(f'<p class="note">The fit failed: {_e(model.error)}</p>')
    if model.fixed_effects:
        parts.append(_table(["fixed effect", "estimate"],
                            [[_e(k), _num(v)] for k, v in model.fixed_effects.items()],
                            numeric=(1,)))
    if model.variance_components:
        parts.append(_table(["variance component", "estimate"],
                            [[_e(k), _num(v)] for k, v in model.variance_components.items()],
                            numeric=(1,)))
    for warning in model.warnings:
        parts.append(f'<p class="note">{_e(warning)}</p>')
    return "".join(parts)


def _figure_block(figure: ReportFigure) -> str:
    if figure.png is None:
        return (f"<figure><h3>{_e(figure.title)}</h3><p class=\"note\">Not drawn: "
                f"{_e(figure.note)}</p></figure>")
    return (f"<figure><h3>{_e(figure.title)}</h3><img alt=\"{_e(figure.title)}\" "
            f"src=\"data:image/png;base64,{figure.png}\"><figcaption>{_e(figure.caption)}"
            f"</figcaption></figure>")


def render_report(*, title: str, source: str | None, options: Mapping[str, float],
                  counts: Mapping[str, Mapping[str, int]], excluded: Sequence[Exclusion],
                  pooled: Mapping[str, float | None], nominal: Mapping[str, TestResult],
                  hypotheses: Mapping[str, TestResult], secondary: Mapping[str, TestResult],
                  improvement: Mapping[str, TestResult], robustness_model: MixedModelSummary | None,
                  figures: Sequence[ReportFigure]) -> str:
    """The whole report as one HTML document."""
    generated = datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    out = [f"<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">"
           f"<title>{_e(title)}</title><style>{_STYLE}</style></head><body>",
           f"<h1>{_e(title)}</h1>",
           f"<p>Generated {_e(generated)} by <code>interpret analyze</code>"
           + (f" from <code>{_e(source)}</code>" if source else "") + ".</p>"]

    out.append("<h2>Participants</h2>")
    out.append(_table(["condition", "enrolled", "analysed", "excluded (outlier)", "withdrawn",
                       "incomplete"],
                      [[_e(name), *(str(c.get(k, 0)) for k in ("enrolled", "analysed", "excluded",
                                                                "withdrawn", "incomplete"))]
                       for name, c in counts.items()], numeric=(1, 2, 3, 4, 5)))
    mean, sd = pooled.get("mean"), pooled.get("sd")
    out.append(f"<p>Outlier rule: a complete participant whose nominal average speed lies more "
               f"than {_e(pooled.get('threshold_sd'))} SD from the pooled mean of all complete "
               f"participants (N = {_e(pooled.get('n'))}, M = {_num(mean)}, SD = {_num(sd)}) "
               f"is excluded.</p>")
    out.append("<h3>Not analysed</h3>")
    if excluded:
        out.append(_table(["participant", "condition", "why", "reason"],
                          [[_e(e.participant_id), _e(e.condition), _e(e.kind), _e(e.reason)]
                           for e in excluded]))
    else:
        out.append("<p>Every participant was analysed.</p>")

    out.append("<h2>Results</h2>")
    ordered: list[tuple[str, TestResult]] = [("nominal", r) for r in nominal.values()]
    for key, result in hypotheses.items():
        ordered.append((key, result))
        if key == "H5" and "perception_unseen" in secondary:
            ordered.append(("H5 (secondary)", secondary["perception_unseen"]))
    ordered += [("secondary", r) for k, r in secondary.items() if k != "perception_unseen"]
    ordered += [("improvement", r) for r in improvement.values()]
    out.append(_results_table(ordered))
    out.append("<h3>Verdicts in words</h3>")
    out.append(_verdict_list(ordered))
    out.append("<p>t-statistics are ttest(baseline, InterPReT), as in the paper: a negative t "
               "means InterPReT scored higher. U is the baseline's Mann–Whitney U. H2–H4 are "
               "Holm–Šidák corrected together.</p>")

    out.append("<h2>Robustness: the mixed model (H2–H4)</h2>")
    robust = {k: hypotheses[k] for k in ("H2", "H3", "H4") if k in hypotheses}
    out.append(_contrast_table(robust))
    out.append(_model_block(robustness_model))

    out.append("<h2>Improvement over trials</h2>")
    out.append(_contrast_table(improvement, what="model", corrected="p corrected"))
    for result in improvement.values():
        out.append(f"<p>{_e(result.verdict)}</p>")

    out.append("<h2>Figures</h2>")
    out.extend(_figure_block(f) for f in figures)

    notes = [(r.key, n) for r in [*nominal.values(), *hypotheses.values(), *secondary.values(),
                                  *improvement.values()] for n in r.notes]
    if notes:
        out.append("<h2>Notes</h2><ul>")
        out.extend(f"<li>{_e(key)}: {_e(note)}</li>" for key, note in dict.fromkeys(notes))
        out.append("</ul>")

    out.append("<h2>Options</h2>")
    out.append(_table(["option", "value"], [[_e(k), _e(v)] for k, v in options.items()],
                      numeric=(1,)))
    out.append("</body></html>")
    return "\n".join(out)


def write_results_csv(results: Iterable[TestResult], path: Path) -> Path:
    """One row per test."""
    frame = pd.DataFrame([r.csv_row() for r in results])
    for column in [c for c in frame.columns if c.startswith("n_")]:
        frame[column] = frame[column].astype("Int64")
    frame.to_csv(path, index=False)
    return path
