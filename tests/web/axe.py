"""axe-core in the browser tests: every page is checked for serious or critical violations.

axe-core comes from the npm registry at test time (`npm pack`, a pinned version, cached under
the user's cache folder), never from a CDN and never served to users: it is injected into the
page under test only. Without npm or the registry the check skips and says why.
"""

from __future__ import annotations

import os
import subprocess
import tarfile
import tempfile
from pathlib import Path
from typing import Any

import pytest

AXE_VERSION = "4.14.1"
CACHE = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "interpret-tests"
#: Impacts that fail a page (axe's "moderate" and "minor" are reported, not failed).
FAILING = ("serious", "critical")

_RUN = """async (failing) => {
  const result = await axe.run(document, { resultTypes: ["violations"] });
  const where = (v) => v.nodes.slice(0, 4).map((n) => n.target.join(" ")).join(", ");
  return result.violations.filter((v) => failing.includes(v.impact))
    .map((v) => `${v.id} (${v.impact}): ${v.help} at ${where(v)}`);
}"""


def axe_script() -> Path:
    """axe.min.js of `AXE_VERSION`, fetched once with npm into the cache."""
    target = CACHE / f"axe-core-{AXE_VERSION}" / "axe.min.js"
    if target.exists():
        return target
    with tempfile.TemporaryDirectory() as folder:
        try:
            subprocess.run(["npm", "pack", f"axe-core@{AXE_VERSION}", "--silent",
                            "--pack-destination", folder], check=True, timeout=180,
                           capture_output=True)
        except (OSError, subprocess.SubprocessError) as error:
            pytest.skip(f"axe-core could not be fetched with npm ({error}): install npm and "
                        "reach the npm registry to run the accessibility checks")
        (archive,) = Path(folder).glob("axe-core-*.tgz")
        with tarfile.open(archive) as tar:
            member = tar.extractfile("package/axe.min.js")
            assert member is not None
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(member.read())
    return target


def serious_violations(page: Any) -> list[str]:
    """The page's serious and critical axe violations, one line each (rule, help, where)."""
    if not page.evaluate("typeof window.axe !== 'undefined'"):
        page.add_script_tag(path=str(axe_script()))
    return list(page.evaluate(_RUN, list(FAILING)))


def assert_accessible(page: Any) -> None:
    violations = serious_violations(page)
    assert not violations, f"{page.url}: axe-core found\n" + "\n".join(violations)
