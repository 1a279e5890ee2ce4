"""The tree stays `mypy` clean (strict on shared/), checked with every test run like ruff is.

The files and flags are pyproject.toml's [tool.mypy]; mypy's cache (.mypy_cache) makes a run
after the first one take seconds. mypy itself refuses an unneeded `# type: ignore`
(`warn_unused_ignores`) and one without an error code (`ignore-without-code`); the test here
asks each one that stays to say why, after it: `# type: ignore[attr-defined]  # <reason>`."""

from __future__ import annotations

import re
import subprocess
import sys
import tokenize
import tomllib
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: A `type: ignore` in a comment, its bracketed error codes and what follows them.
_IGNORE = re.compile(r"(?:^|#)\s*type:\s*ignore(?P<codes>\[[a-z0-9-]+(?:,\s*[a-z0-9-]+)*\])?"
                     r"(?P<rest>.*)$")
#: What must follow the codes: a second comment with some words in it.
_REASON = re.compile(r"^\s+#\s*\w.{2,}")


def _config() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mypy"]


@pytest.mark.slow
def test_mypy_finds_nothing() -> None:
    result = subprocess.run([sys.executable, "-m", "mypy"], capture_output=True, text=True,
                            cwd=ROOT, timeout=1200)
    assert result.returncode == 0, result.stdout + result.stderr


def test_every_shared_package_is_checked_strictly() -> None:
    # A new package under shared/interpretrt must join the strict list, not slip past it.
    strict = next(o["module"] for o in _config()["overrides"] if o.get("disallow_untyped_defs"))
    shared = ROOT / "shared" / "interpretrt"
    expected = {f"interpretrt.{p.name}.*" for p in shared.iterdir()
                if p.is_dir() and (p / "__init__.py").exists()}
    expected |= {f"interpretrt.{p.stem}" for p in shared.glob("*.py")}
    assert expected == set(strict)


def _ignore_problem(comment: str) -> str | None:
    """What is wrong with a comment's `type: ignore` (None: nothing, or no such pragma)."""
    match = _IGNORE.search(comment)
    if match is None:
        return None
    if match.group("codes") is None:
        return "names no error code"
    if not _REASON.match(match.group("rest")):
        return "gives no reason after its code"
    return None


def _comments(path: Path) -> Iterator[tuple[int, str]]:
    with path.open("rb") as source:
        for token in tokenize.tokenize(source.readline):
            if token.type == tokenize.COMMENT:
                yield token.start[0], token.string


@pytest.mark.parametrize(("comment", "problem"), [
    ("# type: ignore[attr-defined]  # celery's stubs lack it", None),
    ("# type: ignore[arg-type, misc]  # pydantic checks them", None),
    ("# an ordinary comment", None),
    ("# type: ignore", "names no error code"),
    ("# type:ignore  # a reason, but for what", "names no error code"),
    ("# type: ignore[attr-defined]", "gives no reason after its code"),
    ("# type: ignore[attr-defined]  #", "gives no reason after its code"),
    ("# noqa: E501  # type: ignore[misc]", "gives no reason after its code"),
])
def test_the_type_ignore_check_tells_a_good_comment_from_a_bad_one(comment: str,
                                                                   problem: str | None) -> None:
    assert _ignore_problem(comment) == problem


def test_every_type_ignore_names_its_error_code_and_why() -> None:
    bad = []
    for path in sorted([*ROOT.glob("shared/**/*.py"), *ROOT.glob("services/**/*.py")]):
        for line, comment in _comments(path):
            if problem := _ignore_problem(comment):
                bad.append(f"{path.relative_to(ROOT)}:{line}: {problem}: {comment}")
    assert not bad, ("each `# type: ignore` names its error code and says why after it, as in "
                     "`# type: ignore[attr-defined]  # celery's stubs lack it`:\n"
                     + "\n".join(bad))
