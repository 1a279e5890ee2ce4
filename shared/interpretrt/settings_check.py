"""Configuration mistakes said in a sentence: a settings class's refusal, and misspelt variables.

Every part reads `INTERPRET_*` variables through a pydantic-settings class. When one refuses its
environment, pydantic's error is a traceback that names fields, not variables; `describe_refusal`
turns it into one line per variable, and never repeats a value (a value may be a secret: every
settings class also sets `hide_input_in_errors`). A misspelt variable is silently ignored by
pydantic-settings; `unknown_variables` finds the `INTERPRET_*` names no part reads, each with the
closest one that exists, and the services log them at start (`warn_unknown_variables`).
"""

from __future__ import annotations

import difflib
import logging
import os
import sys
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass

from pydantic import ValidationError
from pydantic_settings import BaseSettings

PREFIX = "INTERPRET_"
#: Read by something other than a settings class (the worker images' start command).
READ_ELSEWHERE = frozenset({"INTERPRET_WORKER_QUEUE", "INTERPRET_WORKER_NODE",
                            "INTERPRET_WORKER_CONCURRENCY"})
#: The test suite's own switches (tests/), never read by the system.
TEST_PREFIX = "INTERPRET_TEST_"
#: Names that were read once and are not any more, with the one that took their place: a lab's
#: old `.env` is told what to change instead of being ignored in silence.
RENAMED = {
    # Every part finds the store through the same two variables (issue #15).
    "INTERPRET_JOBS_STORE_URL": "INTERPRET_STORE_URL",
    "INTERPRET_JOBS_STORE_TOKEN": "INTERPRET_STORE_TOKEN",
    "INTERPRET_GATEWAY_STORE_URL": "INTERPRET_STORE_URL",
    "INTERPRET_GATEWAY_STORE_TOKEN": "INTERPRET_STORE_TOKEN",
}


@dataclass(frozen=True)
class UnknownVariable:
    """An `INTERPRET_*` variable no part reads, and the known name it most resembles."""

    name: str
    suggestion: str | None
    #: The name was read by an earlier version; `suggestion` is the one that replaced it.
    renamed: bool = False

    def sentence(self) -> str:
        if self.renamed:
            return (f"{self.name} is no longer read: set {self.suggestion} instead (every part "
                    "of InterPReT reads that one)")
        hint = f" (did you mean {self.suggestion}?)" if self.suggestion else ""
        return f"{self.name} is set but no part of InterPReT reads it{hint}"


def unknown_variables(environ: Mapping[str, str] | None = None) -> list[UnknownVariable]:
    """The `INTERPRET_*` names in `environ` (default: this process's) that nothing reads."""
    environ = os.environ if environ is None else environ
    names = sorted(name for name in environ
                   if name.startswith(PREFIX) and not name.startswith(TEST_PREFIX))
    if not names:
        return []
    from interpretrt.launcher.settings_catalog import all_variable_names

    known = all_variable_names() | READ_ELSEWHERE
    return [UnknownVariable(name, RENAMED[name], renamed=True) if name in RENAMED
            else UnknownVariable(name, _closest(name, known))
            for name in names if name not in known]


def _closest(name: str, known: set[str]) -> str | None:
    matches = difflib.get_close_matches(name, sorted(known), n=1, cutoff=0.8)
    return matches[0] if matches else None


def warn_unknown_variables(say: Callable[[str], object] | None = None) -> list[UnknownVariable]:
    """Tell (`say`, default: this module's logger) about every unknown `INTERPRET_*` variable."""
    found = unknown_variables()
    for variable in found:
        (say or _log.warning)(variable.sentence())
    return found


def describe_refusal(exc: ValidationError) -> str | None:
    """The refusal of a settings class as lines naming variables; None for other errors."""
    cls = _settings_class(exc.title)
    if cls is None:
        return None
    from interpretrt.launcher.settings_catalog import settings_of

    settings = settings_of(cls)
    names = {name: setting.names for name, setting in zip(cls.model_fields, settings, strict=True)}
    lines = [f"The {cls.__name__} configuration was refused:"]
    for error in exc.errors(include_input=False, include_url=False):
        field = str(error["loc"][0]) if error["loc"] else ""
        message = error["msg"].removeprefix("Value error, ")
        variables = " or ".join(names.get(field, ())) or field
        lines.append(f"  {variables}: {message}" if variables else f"  {message}")
    return "\n".join(lines)


def _settings_class(title: str) -> type[BaseSettings] | None:
    from interpretrt.launcher.settings_catalog import installed_parts

    for _, _, cls in installed_parts():
        if cls.__name__ == title:
            return cls
    return None


@contextmanager
def refusal_exits(code: int = 2) -> Iterator[None]:
    """Around a program's start: a settings refusal ends it with the sentence and `code`,
    instead of a traceback; any other error goes on as it was."""
    try:
        yield
    except ValidationError as exc:
        text = describe_refusal(exc)
        if text is None:
            raise
        print(text, file=sys.stderr, flush=True)
        raise SystemExit(code) from None


_log = logging.getLogger("interpretrt.settings")
