"""Every parse of a structure's code goes through `interpretrt.policy.parsing.parse`, one thread
at a time: CPython 3.11's tree-to-objects state is shared by threads, and two parses at once can
fail with "AST constructor recursion depth mismatch" (seen in CI with a threads-pool restructure
worker's checks). The failure is too rare to provoke on demand, so these check the cause's cure:
each parsing entry point waits while the lock is held, and nothing parses around it."""

from __future__ import annotations

import contextlib
import re
import threading
from collections.abc import Callable
from pathlib import Path

import pytest

from interpretrt.policy import parsing
from interpretrt.policy.param_forms import parameter_forms
from interpretrt.policy.structure import parse_source
from interpretrt.policy.validation import validate_code
from interpretrt.restructurer.features import _returned_names

ROOT = Path(__file__).resolve().parents[2]
CODE = "class RacecarPolicy:\n    def forward(self, obs):\n        return obs\n"


@pytest.mark.parametrize("entry", [validate_code, parameter_forms, parse_source,
                                   _returned_names],
                         ids=["validate_code", "parameter_forms", "parse_source",
                              "features._returned_names"])
def test_each_entry_point_parses_under_the_lock(entry: Callable[[str], object]) -> None:
    finished = threading.Event()

    def run() -> None:
        with contextlib.suppress(Exception):  # a rejection is fine: only the wait matters here
            entry(CODE)
        finished.set()

    with parsing._LOCK:
        thread = threading.Thread(target=run, daemon=True)
        thread.start()
        # While the lock is held, an entry point that parses through it cannot finish.
        assert not finished.wait(0.5), f"{entry.__name__} parsed without the lock"
    assert finished.wait(30), f"{entry.__name__} did not finish once the lock was free"


def test_nothing_in_the_project_calls_ast_parse_directly() -> None:
    calls = []
    for folder in ("shared", "services"):
        for path in (ROOT / folder).rglob("*.py"):
            if path.name == "parsing.py" and path.parent.name == "policy":
                continue
            for number, line in enumerate(path.read_text().splitlines(), 1):
                if re.search(r"\bast\.parse\(", line):
                    calls.append(f"{path.relative_to(ROOT)}:{number}")
    assert not calls, f"parse through interpretrt.policy.parsing.parse instead: {calls}"
