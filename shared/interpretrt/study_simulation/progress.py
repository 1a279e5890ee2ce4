"""The live display of a simulated study: one bar per protocol phase, counting the participants
who finished it, and a line per runner phase (system, enrolment, export, analysis).

With `--json` the display goes to stderr (stdout holds only the JSON object). Without bars (not
a terminal, or `--no-progress`) each finished phase is one line with the running count instead,
so a log shows the study move.
"""

from __future__ import annotations

import time
from types import TracebackType

from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
)

#: The participants' phases, in protocol order, with what the bar says.
PHASES: dict[str, str] = {
    "consent": "consent",
    "background": "background survey",
    "practice": "practice",
    "teaching": "teaching",
    "submit": "submitted",
    "questionnaire": "questionnaire",
    "bonus": "bonus known",
    "finish": "done (debrief)",
}


class StudyProgress:
    """Counts per phase; `done(phase)` is safe to call from any participant's task."""

    def __init__(self, console: Console, totals: dict[str, int], live: bool = True) -> None:
        self.console = console
        self.totals = totals
        self.counts = dict.fromkeys(PHASES, 0)
        self.failed = 0
        self.progress: Progress | None = None
        self.tasks: dict[str, TaskID] = {}
        self.began = time.monotonic()
        if live and console.is_terminal:
            self.progress = Progress(TextColumn("{task.description:<18}"), BarColumn(),
                                     MofNCompleteColumn(), TimeElapsedColumn(), console=console,
                                     transient=False)

    def __enter__(self) -> StudyProgress:
        self.began = time.monotonic()  # the lines count from the participants' start
        if self.progress is not None:
            self.progress.start()
            self.tasks = {name: self.progress.add_task(text, total=self.totals.get(name, 0))
                          for name, text in PHASES.items()}
        return self

    def __exit__(self, kind: type[BaseException] | None, error: BaseException | None,
                 trace: TracebackType | None) -> None:
        if self.progress is not None:
            self.progress.stop()

    def done(self, phase: str, who: str = "") -> None:
        self.counts[phase] += 1
        if self.progress is not None and phase in self.tasks:
            self.progress.advance(self.tasks[phase])
        elif self.progress is None:
            self.say(f"{time.monotonic() - self.began:7.1f} s  {who}: {PHASES.get(phase, phase)}"
                     f" ({self.counts[phase]} of {self.totals.get(phase, 0)})")

    def say(self, line: str) -> None:
        self.console.print(escape(line), highlight=False)

    def failure(self, message: str) -> None:
        self.failed += 1
        self.console.print(f"[red]failed:[/red] {escape(message)}", highlight=False)
