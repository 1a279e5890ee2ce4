"""The package surface: exported names, lazy loading."""

from __future__ import annotations

import subprocess
import sys

import interpretrt.carracing as carracing


def test_exported_names() -> None:
    for name in carracing.__all__:
        assert getattr(carracing, name) is not None
    assert carracing.ENV_ID == "interpret/StructuredCarRacing-v0"


def test_importing_the_package_loads_no_physics() -> None:
    code = (
        "import sys, interpretrt.carracing, interpretrt.carracing.start;"
        "bad = [m for m in ('gymnasium', 'Box2D', 'pygame') if m in sys.modules];"
        "sys.exit(1 if bad else 0)"
    )
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
