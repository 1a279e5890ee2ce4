"""Loading the tidy CSVs: a directory or a .zip, typed columns, and clear errors that name the
file, the column and what was expected."""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from interpretrt.analysis import AnalysisInputError, StudyData, load_study_data
from tests.analysis.helpers import small_study


@pytest.fixture
def study_dir(tmp_path: Path) -> Path:
    return small_study(seed=1, n_per_condition=3, n_withdrawn=1).write_csvs(tmp_path / "study")


def _edit(directory: Path, name: str, change) -> None:
    frame = pd.read_csv(directory / name, dtype=str, keep_default_na=False)
    change(frame)
    frame.to_csv(directory / name, index=False)


def test_a_directory_loads_typed(study_dir: Path) -> None:
    data = load_study_data(study_dir)
    people = data.participants
    assert people["participant_id"].dtype == np.int64
    assert people["sus_sum"].dtype == np.float64
    assert set(people["condition"]) == {"interpret", "baseline"}
    withdrawn = people[people["status"] == "withdrawn"].iloc[0]
    assert np.isnan(withdrawn["nominal_eas"]) and np.isnan(withdrawn["demo_steps"])
    assert data.evaluation_runs["track_seed"].dtype == np.int64
    assert set(data.evaluation_runs["suite_condition"]) == {"nominal", "unseen", "edge",
                                                            "noise_low", "noise_high"}
    assert data.trials["trial_index"].min() == 1


def test_a_zip_with_the_files_in_a_folder_loads(study_dir: Path, tmp_path: Path) -> None:
    archive = tmp_path / "export.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        for file in study_dir.iterdir():
            zf.write(file, f"study-42/{file.name}")
    data = load_study_data(archive)
    pd.testing.assert_frame_equal(data.participants, load_study_data(study_dir).participants)


def test_a_missing_source_or_file(study_dir: Path, tmp_path: Path) -> None:
    with pytest.raises(AnalysisInputError, match="does not exist"):
        load_study_data(tmp_path / "nowhere")
    (study_dir / "trials.csv").unlink()
    with pytest.raises(AnalysisInputError, match=r"^trials\.csv: is missing"):
        load_study_data(study_dir)
    archive = tmp_path / "partial.zip"
    with zipfile.ZipFile(archive, "w") as zf:
        zf.write(study_dir / "participants.csv", "participants.csv")
    with pytest.raises(AnalysisInputError, match=r"evaluation_runs\.csv: is missing from"):
        load_study_data(archive)
    not_zip = tmp_path / "notes.txt"
    not_zip.write_text("hello")
    with pytest.raises(AnalysisInputError, match="neither a directory nor a .zip"):
        load_study_data(not_zip)


def test_a_missing_column_is_named(study_dir: Path) -> None:
    _edit(study_dir, "participants.csv", lambda f: f.pop("sus_sum"))
    with pytest.raises(AnalysisInputError) as caught:
        load_study_data(study_dir)
    error = caught.value
    assert (error.file, error.column) == ("participants.csv", "sus_sum")
    assert "needs participant_id, condition, status" in str(error)


@pytest.mark.parametrize(("name", "column", "value", "expected"), [
    ("participants.csv", "condition", "control", "one of 'interpret', 'baseline'"),
    ("participants.csv", "status", "done", "one of 'complete', 'withdrawn', 'incomplete'"),
    ("participants.csv", "perception_seen", "9", "an integer from 1 to 7"),
    ("participants.csv", "sus_sum", "high", "a number from 0 to 40"),
    ("participants.csv", "demo_steps", "12.5", "an integer of at least 0"),
    ("evaluation_runs.csv", "eas", "fast", "a number (or empty)"),
    ("evaluation_runs.csv", "suite_condition", "rain", "one of 'nominal'"),
    ("evaluation_runs.csv", "track_seed", "", "an integer"),
    ("trials.csv", "trial_index", "0", "an integer of at least 1"),
])
def test_a_bad_cell_is_named(study_dir: Path, name: str, column: str, value: str,
                             expected: str) -> None:
    def change(frame: pd.DataFrame) -> None:
        frame.loc[1, column] = value
    _edit(study_dir, name, change)
    with pytest.raises(AnalysisInputError) as caught:
        load_study_data(study_dir)
    message = str(caught.value)
    assert message.startswith(f"{name}, column '{column}': data row 2")
    assert expected in message


def test_cross_file_consistency(study_dir: Path) -> None:
    def stranger(frame: pd.DataFrame) -> None:
        frame.loc[0, "participant_id"] = "999"
    _edit(study_dir, "trials.csv", stranger)
    with pytest.raises(AnalysisInputError, match="participant 999 is not in participants.csv"):
        load_study_data(study_dir)


def test_a_condition_that_disagrees_with_participants(study_dir: Path) -> None:
    def swap(frame: pd.DataFrame) -> None:
        frame.loc[0, "condition"] = ("baseline" if frame.loc[0, "condition"] == "interpret"
                                     else "interpret")
    _edit(study_dir, "evaluation_runs.csv", swap)
    with pytest.raises(AnalysisInputError, match="but participants.csv says"):
        load_study_data(study_dir)


def test_from_frames_checks_in_memory_frames() -> None:
    data = small_study(seed=2, n_per_condition=2)
    people = data.participants.copy()
    people["participant_id"] = people["participant_id"].astype(str)
    again = StudyData.from_frames(people, data.evaluation_runs, data.trials)
    assert again.participants["participant_id"].dtype == np.int64
    with pytest.raises(AnalysisInputError, match="appears more than once"):
        StudyData.from_frames(pd.concat([people, people.iloc[:1]]), data.evaluation_runs,
                              data.trials)
    with pytest.raises(AnalysisInputError, match="participant_id"):
        StudyData.from_frames(people.drop(columns=["participant_id"]), data.evaluation_runs,
                              data.trials)
