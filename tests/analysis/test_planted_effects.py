"""A full-size synthetic study (34 analysed participants x 518 runs, as in the paper) with
planted effects: the analysis finds what was planted and nothing that was not.

One `run_analysis` for the whole module: the crossed mixed model on 17 612 runs is the slow
part, and its fitting time is measured and must stay under 60 s on this 2-core machine.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pandas as pd
import pytest

from interpretrt.analysis import AnalysisResult, run_analysis, simulate_tidy_study

PLANTED = {"unseen": 10.0, "edge": 0.0, "noisy": 12.0, "demo_steps_ratio": 0.5,
           "perception_seen": 1.5, "trial_slope_interpret": 1.5, "trial_slope_baseline": 0.0}
SEED = 7


@pytest.fixture(scope="module")
def analysed(tmp_path_factory: pytest.TempPathFactory) -> tuple[AnalysisResult, float]:
    data = simulate_tidy_study(SEED, 17, PLANTED, plant_outlier=True, n_withdrawn=2,
                               n_incomplete=1)
    started = time.perf_counter()
    result = run_analysis(data, tmp_path_factory.mktemp("full"), title="Planted study")
    return result, time.perf_counter() - started


def _inside(result, value: float) -> bool:
    return result.ci_low <= value <= result.ci_high


def test_the_full_mixed_model_fits_in_reasonable_time(analysed) -> None:
    result, elapsed = analysed
    model = result.robustness_model
    assert (model.n_obs, model.n_participants, model.n_tracks) == (34 * 518, 34, 11)
    assert model.converged is True
    print(f"\n34 x 518 crossed mixed model: fitted in {model.seconds:.2f} s "
          f"({model.cpu_seconds:.2f} s CPU); whole analysis with figures {elapsed:.2f} s")
    assert model.seconds < 60.0
    assert set(model.variance_components) == {"var(participant)", "var(track)",
                                              "var(residual)"}


def test_planted_robustness_effects_are_recovered(analysed) -> None:
    result, _ = analysed
    h2, h3, h4 = (result.hypotheses[k] for k in ("H2", "H3", "H4"))
    assert _inside(h2, 10.0) and h2.supported
    assert _inside(h3, 0.0) and not h3.supported
    assert _inside(h4, 12.0) and h4.supported
    assert h3.verdict.startswith("Not supported: no evidence")
    # Holm-Sidak: the corrected p-values are no smaller than the raw ones.
    for h in (h2, h3, h4):
        assert h.p_corrected >= h.p and h.statistic_name == "z"
    assert h2.estimate_name == "contrast β1"


def test_other_planted_effects(analysed) -> None:
    result, _ = analysed
    h1, h5, h6 = (result.hypotheses[k] for k in ("H1", "H5", "H6"))
    assert h1.supported and h1.estimate < 0 and h1.statistic > 0  # ttest(baseline, interpret)
    assert h5.supported and h5.statistic_name == "U"
    assert _inside(h6, 0.0)  # no SUS difference was planted
    interpret, baseline = result.improvement["interpret"], result.improvement["baseline"]
    assert _inside(interpret, 1.5) and interpret.supported
    assert _inside(baseline, 0.0) and not baseline.supported
    assert not result.nominal["welch"].supported  # no nominal difference planted


def test_the_planted_outlier_and_the_dropouts_are_listed_not_analysed(analysed) -> None:
    result, _ = analysed
    by_kind = {}
    for entry in result.excluded:
        by_kind.setdefault(entry["kind"], []).append(entry)
    [outlier] = by_kind["outlier"]
    assert outlier["participant_id"] == 35 and outlier["condition"] == "baseline"
    assert "SD from the mean of all complete participants (N = 35" in outlier["reason"]
    assert [e["participant_id"] for e in by_kind["withdrawn"]] == [36, 37]
    assert [e["participant_id"] for e in by_kind["incomplete"]] == [38]
    counts = result.participants
    assert counts["total"] == {"enrolled": 38, "analysed": 34, "excluded": 1, "withdrawn": 2,
                               "incomplete": 1}
    assert counts["baseline"]["analysed"] == counts["interpret"]["analysed"] == 17
    assert result.hypotheses["H1"].groups["baseline"].n == 17


def test_json_csv_and_report(analysed) -> None:
    result, _ = analysed
    data = json.loads(result.to_json())
    for key in ("participants", "excluded", "hypotheses", "nominal", "improvement", "report",
                "results_csv"):
        assert key in data
    assert sorted(data["hypotheses"]) == ["H1", "H2", "H3", "H4", "H5", "H6"]
    for hypothesis in data["hypotheses"].values():
        for field in ("test", "statistic", "p", "supported", "df", "verdict",
                      "mean_interpret", "sd_baseline", "n_interpret"):
            assert field in hypothesis
    assert data["hypotheses"]["H5"]["secondary"]["key"] == "H5_unseen"
    assert Path(data["report"]).is_absolute()
    table = pd.read_csv(data["results_csv"])
    assert list(table["key"]) == ["nominal_welch", "nominal_tost", "H1", "H2", "H3", "H4", "H5",
                                  "H6", "H5_unseen", "completion_time", "improvement_interpret",
                                  "improvement_baseline"]
    assert table.loc[table["key"] == "H2", "p_corrected"].notna().all()
    html = Path(data["report"]).read_text()
    assert html.count('src="data:image/png;base64,') == 7
    assert "Holm–Šidák" in html and "Planted study" in html
