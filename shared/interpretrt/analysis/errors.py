"""The one error the analysis raises on purpose: a study's tidy data cannot be analysed.

Its message names the file, the column (when there is one) and what was expected, so a lab can
fix its export without reading Python.
"""

from __future__ import annotations


class AnalysisInputError(ValueError):
    """A tidy CSV is missing, unreadable, or has a column of the wrong name, type or range."""

    def __init__(self, file: str, problem: str, column: str | None = None) -> None:
        self.file = file
        self.column = column
        self.problem = problem
        where = f"{file}, column {column!r}" if column else file
        super().__init__(f"{where}: {problem}")
