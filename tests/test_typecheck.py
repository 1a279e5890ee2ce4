"""The tree stays `mypy` clean (strict on shared/), checked with every test run like ruff is.

The files and flags are pyproject.toml's [tool.mypy]; mypy's cache (.mypy_cache) makes a run
after the first one take seconds."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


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
