"""The simulated study's printout and timings, from outcomes and an analysis-shaped result."""

from __future__ import annotations

import io

from rich.console import Console

from interpretrt.study_simulation.report import paper_table, participants_table, timings_block
from interpretrt.study_simulation.session import Outcome


def _outcome(condition: str, stage: str, **fields: object) -> Outcome:
    outcome = Outcome(label=f"S-{condition}", archetype="gamer", condition=condition,
                      stage=stage)
    for name, value in fields.items():
        setattr(outcome, name, value)
    return outcome


def test_timings_gather_phases_steps_jobs_and_evaluations() -> None:
    outcomes = [_outcome("interpret", "done", seconds={"practice": 10.0, "teaching": 30.0},
                         job_stages=[{"train": 4.0, "test": 2.0}], test_seconds=[3.0, 5.0]),
                _outcome("baseline", "done", seconds={"practice": 20.0},
                         job_stages=[{"train": 6.0}])]
    evaluations = [{"created_at": "2026-12-17T10:00:00Z", "started_at": "2026-12-17T10:00:02Z",
                    "finished_at": "2026-12-17T10:01:02Z"}]
    block = timings_block({"participants_s": 40.0}, outcomes, 55.0, evaluations)
    assert block["total_s"] == 55.0 and block["phases"] == {"participants_s": 40.0}
    assert block["participant_steps"]["practice"] == {"n": 2, "mean_s": 15.0, "median_s": 15.0,
                                                      "max_s": 20.0}
    assert block["train_and_test_stages"]["train"]["mean_s"] == 5.0
    assert block["test_drives"]["max_s"] == 5.0
    assert block["evaluation_jobs"]["queued"]["mean_s"] == 2.0
    assert block["evaluation_jobs"]["running"]["mean_s"] == 60.0


def test_tables_render_groups_statistics_and_verdicts() -> None:
    test = {"key": "H1", "title": "Demonstration steps", "statistic_name": "t",
            "statistic": 2.479, "df": 24.38, "p": 0.02, "p_corrected": None, "supported": True,
            "estimate": -4244.6, "se": 1712.0,
            "groups": {"interpret": {"n": 17, "mean": 5454.5, "sd": 3315.9},
                       "baseline": {"n": 17, "mean": 9699.1, "sd": 6233.4}}}
    missing = {"key": "H5", "title": "Perception", "p": None, "supported": False, "groups": {}}
    out = io.StringIO()
    console = Console(file=out, width=200)
    console.print(paper_table({"hypotheses": {"H1": test, "H5": missing}}))
    console.print(participants_table([_outcome("interpret", "done", bonus=2.5, trials=[50.0],
                                               submitted_trial=1),
                                      _outcome("baseline", "withdrawn")]))
    text = out.getvalue()
    assert "5454.50 (3315.90)" in text and "t(24.38) = 2.479" in text and "0.0200" in text
    assert "yes" in text and "no data" in text
    assert "InterPReT" in text and "baseline" in text
