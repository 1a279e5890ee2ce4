"""A study's tidy data: the three CSVs the study export writes, loaded and checked.

    participants.csv     one row per participant: condition, status and the per-person measures
    evaluation_runs.csv  one row per evaluation run of a submitted policy
    trials.csv           one row per train-and-test: the nominal average speed of that policy

`load_study_data(path)` reads them from a directory or a .zip (the files may sit in one folder
inside the archive); `StudyData.from_frames(...)` checks frames built in memory the same way.
Every problem raises `AnalysisInputError` naming the file, the column and what was expected.
Extra columns are kept and ignored.
"""

from __future__ import annotations

import io
import zipfile
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import pandas as pd

from interpretrt.analysis.errors import AnalysisInputError

CONDITIONS = ("interpret", "baseline")
STATUSES = ("complete", "withdrawn", "incomplete")
SUITE_CONDITIONS = ("nominal", "unseen", "edge", "noise_low", "noise_high")

PARTICIPANTS_FILE = "participants.csv"
RUNS_FILE = "evaluation_runs.csv"
TRIALS_FILE = "trials.csv"
FILES = (PARTICIPANTS_FILE, RUNS_FILE, TRIALS_FILE)

# Cells that mean "no value" besides the empty string.
_MISSING = frozenset({"", "na", "nan", "none", "null"})

Kind = Literal["int", "float", "choice"]


@dataclass(frozen=True)
class ColumnSpec:
    """One column of the contract: its kind, whether it may be empty, and its allowed values."""

    name: str
    kind: Kind
    optional: bool = False
    choices: tuple[str, ...] = ()
    low: float | None = None
    high: float | None = None

    def expected(self) -> str:
        if self.kind == "choice":
            text = "one of " + ", ".join(repr(c) for c in self.choices)
        else:
            text = "an integer" if self.kind == "int" else "a number"
            if self.low is not None and self.high is not None:
                text += f" from {self.low:g} to {self.high:g}"
            elif self.low is not None:
                text += f" of at least {self.low:g}"
        return text + (" (or empty)" if self.optional else "")


PARTICIPANT_COLUMNS = (
    ColumnSpec("participant_id", "int"),
    ColumnSpec("condition", "choice", choices=CONDITIONS),
    ColumnSpec("status", "choice", choices=STATUSES),
    ColumnSpec("nominal_eas", "float", optional=True),
    ColumnSpec("demo_steps", "int", optional=True, low=0),
    ColumnSpec("sus_sum", "float", optional=True, low=0, high=40),
    ColumnSpec("perception_seen", "int", optional=True, low=1, high=7),
    ColumnSpec("perception_unseen", "int", optional=True, low=1, high=7),
    ColumnSpec("completion_minutes", "float", optional=True, low=0),
    ColumnSpec("bonus", "float", optional=True),
)
RUN_COLUMNS = (
    ColumnSpec("participant_id", "int"),
    ColumnSpec("condition", "choice", choices=CONDITIONS),
    ColumnSpec("suite_condition", "choice", choices=SUITE_CONDITIONS),
    ColumnSpec("track_seed", "int"),
    ColumnSpec("run_index", "int", low=0),
    ColumnSpec("eas", "float", optional=True),
)
TRIAL_COLUMNS = (
    ColumnSpec("participant_id", "int"),
    ColumnSpec("condition", "choice", choices=CONDITIONS),
    ColumnSpec("trial_index", "int", low=1),
    ColumnSpec("nominal_eas", "float", optional=True),
)
SCHEMAS: dict[str, tuple[ColumnSpec, ...]] = {
    PARTICIPANTS_FILE: PARTICIPANT_COLUMNS,
    RUNS_FILE: RUN_COLUMNS,
    TRIALS_FILE: TRIAL_COLUMNS,
}


@dataclass(frozen=True)
class StudyData:
    """The three tidy tables, typed: ids and required integers as int64, measures as float64
    (NaN where empty), categories as Python strings."""

    participants: pd.DataFrame
    evaluation_runs: pd.DataFrame
    trials: pd.DataFrame

    @classmethod
    def from_frames(cls, participants: pd.DataFrame, evaluation_runs: pd.DataFrame,
                    trials: pd.DataFrame) -> StudyData:
        """Check and type three frames (any dtypes; strings are parsed as in the CSVs)."""
        typed = {
            name: _conform(frame, name, SCHEMAS[name])
            for name, frame in ((PARTICIPANTS_FILE, participants), (RUNS_FILE, evaluation_runs),
                                (TRIALS_FILE, trials))
        }
        data = cls(typed[PARTICIPANTS_FILE], typed[RUNS_FILE], typed[TRIALS_FILE])
        _check_consistency(data)
        return data

    def write_csvs(self, directory: str | Path) -> Path:
        """Write the three tables as the study export would; returns the directory."""
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        self.participants.to_csv(out / PARTICIPANTS_FILE, index=False)
        self.evaluation_runs.to_csv(out / RUNS_FILE, index=False)
        self.trials.to_csv(out / TRIALS_FILE, index=False)
        return out


def load_study_data(path: str | Path) -> StudyData:
    """Load participants.csv, evaluation_runs.csv and trials.csv from a directory or a .zip."""
    source = Path(path)
    if not source.exists():
        raise AnalysisInputError(str(source), "does not exist (expected a directory or a .zip "
                                              "holding " + ", ".join(FILES) + ")")
    if source.is_dir():
        frames = {name: _read_csv(source / name, name) for name in FILES}
    elif zipfile.is_zipfile(source):
        frames = _read_zip(source)
    else:
        raise AnalysisInputError(str(source), "is neither a directory nor a .zip archive")
    return StudyData.from_frames(frames[PARTICIPANTS_FILE], frames[RUNS_FILE],
                                 frames[TRIALS_FILE])


def _read_csv(file: Path, name: str) -> pd.DataFrame:
    if not file.is_file():
        raise AnalysisInputError(name, f"is missing (looked for {file})")
    try:
        return _parse_csv(file.read_bytes(), name)
    except OSError as exc:
        raise AnalysisInputError(name, f"cannot be read: {exc}") from None


def _read_zip(archive: Path) -> dict[str, pd.DataFrame]:
    try:
        with zipfile.ZipFile(archive) as zf:
            members = [m for m in zf.namelist() if not m.endswith("/")]
            frames = {}
            for name in FILES:
                found = [m for m in members if m.rsplit("/", 1)[-1] == name
                         and not m.startswith("__MACOSX/")]
                if not found:
                    raise AnalysisInputError(name, f"is missing from {archive.name}")
                if len(found) > 1:
                    raise AnalysisInputError(name, f"appears {len(found)} times in "
                                                   f"{archive.name}: {', '.join(found)}")
                frames[name] = _parse_csv(zf.read(found[0]), name)
            return frames
    except (zipfile.BadZipFile, OSError) as exc:
        raise AnalysisInputError(str(archive), f"cannot be read as a .zip: {exc}") from None


def _parse_csv(raw: bytes, name: str) -> pd.DataFrame:
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise AnalysisInputError(name, "is not UTF-8 text") from None
    if not text.strip():
        raise AnalysisInputError(name, "is empty (expected a header row with the columns "
                                       + ", ".join(c.name for c in SCHEMAS[name]) + ")")
    try:
        return pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, ValueError) as exc:
        raise AnalysisInputError(name, f"is not a well-formed CSV: {exc}") from None


def _conform(frame: pd.DataFrame, name: str, specs: Iterable[ColumnSpec]) -> pd.DataFrame:
    if not isinstance(frame, pd.DataFrame):
        raise AnalysisInputError(name, f"expected a pandas DataFrame, got {type(frame).__name__}")
    specs = tuple(specs)
    frame = frame.rename(columns=lambda c: str(c).strip())
    missing = [s.name for s in specs if s.name not in frame.columns]
    if missing:
        raise AnalysisInputError(
            name, f"is missing; the file has {', '.join(map(str, frame.columns)) or 'no columns'}"
                  f" and needs {', '.join(s.name for s in specs)}", column=missing[0])
    out = frame.reset_index(drop=True).copy()
    for spec in specs:
        out[spec.name] = _conform_column(out[spec.name], name, spec)
    return out


def _conform_column(column: pd.Series, name: str, spec: ColumnSpec) -> pd.Series:
    if pd.api.types.is_numeric_dtype(column) and not pd.api.types.is_bool_dtype(column):
        values = column.astype("float64")
        empty = values.isna()
        bad = pd.Series(False, index=column.index)
        text = column.astype(str)
    else:
        text = column.map(lambda v: "" if v is None or (isinstance(v, float) and np.isnan(v))
                          else str(v).strip())
        empty = text.str.lower().isin(_MISSING)
        if spec.kind == "choice":
            values = None
            bad = ~empty & ~text.isin(spec.choices)
        else:
            values = pd.to_numeric(text.where(~empty), errors="coerce").astype("float64")
            bad = ~empty & values.isna()
    if bad.any():
        _raise_cell(name, spec, text, bad)
    if empty.any() and not spec.optional:
        row = int(np.flatnonzero(empty.to_numpy())[0])
        raise AnalysisInputError(name, f"data row {row + 1} is empty; expected {spec.expected()}",
                                 column=spec.name)
    if spec.kind == "choice":
        return text.where(~empty, None).astype(object)
    assert values is not None
    finite = values.dropna()
    if not np.isfinite(finite).all():
        _raise_cell(name, spec, text, values.notna() & ~np.isfinite(values.fillna(0.0)))
    if spec.kind == "int":
        _raise_if(name, spec, text, values.notna() & (values != np.round(values)))
    if spec.low is not None:
        _raise_if(name, spec, text, values.notna() & (values < spec.low))
    if spec.high is not None:
        _raise_if(name, spec, text, values.notna() & (values > spec.high))
    if spec.kind == "int" and not spec.optional:
        return values.astype("int64")
    return values


def _raise_if(name: str, spec: ColumnSpec, text: pd.Series, bad: pd.Series) -> None:
    if bad.any():
        _raise_cell(name, spec, text, bad)


def _raise_cell(name: str, spec: ColumnSpec, text: pd.Series, bad: pd.Series) -> None:
    row = int(np.flatnonzero(bad.to_numpy())[0])
    value = text.iloc[row]
    raise AnalysisInputError(
        name, f"data row {row + 1} holds {value!r}; expected {spec.expected()} "
              f"({int(bad.sum())} such cell(s))", column=spec.name)


def _check_consistency(data: StudyData) -> None:
    people = data.participants
    duplicated = people["participant_id"][people["participant_id"].duplicated()]
    if not duplicated.empty:
        raise AnalysisInputError(PARTICIPANTS_FILE, f"participant {int(duplicated.iloc[0])} "
                                 "appears more than once; expected one row per participant",
                                 column="participant_id")
    condition_of = dict(zip(people["participant_id"], people["condition"], strict=True))
    for name, frame in ((RUNS_FILE, data.evaluation_runs), (TRIALS_FILE, data.trials)):
        unknown = sorted(set(frame["participant_id"]) - set(condition_of))
        if unknown:
            raise AnalysisInputError(name, f"participant {unknown[0]} is not in "
                                     f"{PARTICIPANTS_FILE} ({len(unknown)} unknown id(s))",
                                     column="participant_id")
        expected = frame["participant_id"].map(condition_of)
        mismatch = frame["condition"] != expected
        if mismatch.any():
            row = int(np.flatnonzero(mismatch.to_numpy())[0])
            pid = int(frame["participant_id"].iloc[row])
            raise AnalysisInputError(
                name, f"data row {row + 1} gives participant {pid} the condition "
                      f"{frame['condition'].iloc[row]!r}, but {PARTICIPANTS_FILE} says "
                      f"{condition_of[pid]!r}", column="condition")
    repeated = data.trials.duplicated(["participant_id", "trial_index"])
    if repeated.any():
        row = int(np.flatnonzero(repeated.to_numpy())[0])
        trial = int(data.trials["trial_index"].iloc[row])
        pid = int(data.trials["participant_id"].iloc[row])
        raise AnalysisInputError(
            TRIALS_FILE, f"data row {row + 1} repeats trial {trial} of participant {pid}; "
                         "expected one row per participant and trial", column="trial_index")
