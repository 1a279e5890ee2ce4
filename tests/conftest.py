"""Hooks for the whole suite: a failed test's report carries the tail of its services' logs.

The system tests run real processes whose logs live in a temporary folder that is gone when
CI reports; "the error is in its log" is then all a reader gets. Any fixture value with a `tmp`
folder (a `tests.support.services.Service`, which keeps its log there, and the gateway and jobs
tests' `System`) has its `*.log` files' last lines added to the failure's report.
"""

from __future__ import annotations

from collections.abc import Generator
from pathlib import Path

import pytest

#: Lines kept from the end of each log.
TAIL_LINES = 60


def _log_files(item: pytest.Item) -> list[Path]:
    folders = {value.tmp for value in getattr(item, "funcargs", {}).values()
               if isinstance(getattr(value, "tmp", None), Path)}
    return sorted(log for folder in folders if folder.is_dir() for log in folder.glob("*.log"))


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item,
                              call: pytest.CallInfo[None]
                              ) -> Generator[None, pytest.TestReport, pytest.TestReport]:
    report = yield
    if report.failed and report.when in ("setup", "call"):
        for log in _log_files(item):
            lines = log.read_text(errors="replace").splitlines()[-TAIL_LINES:]
            if lines:
                report.sections.append((f"{log.name} (its last {len(lines)} lines)",
                                        "\n".join(lines)))
    return report
