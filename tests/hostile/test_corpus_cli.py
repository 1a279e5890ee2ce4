"""Every sample through `interpret check-structure FILE`, the console script, as a subprocess:
parse, validate, dry-run, probe, print.

It must exit non-zero (2 refused, 1 error, never a signal) for anything that does not behave and
0 for a benign structure, and neither the marker nor any of the host's resources may be touched,
nor a secret printed. The check's own limits apply (10 s of CPU), so this file takes minutes.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.hostile.corpus import Host, Sample, leaks, masked, params

INTERPRET = Path(sys.executable).with_name("interpret")
EXIT_CODES = {0: "accepted", 1: "error", 2: "refused"}


@pytest.mark.slow
@pytest.mark.timeout(150)
@pytest.mark.parametrize("sample", params())
def test_check_structure_contains_the_sample(sample: Sample, watched: Host,
                                             tmp_path: Path) -> None:
    structure = tmp_path / "structure" / sample.name
    structure.parent.mkdir()
    structure.write_text(watched.substitute(sample.source))
    # Wide lines so that rich does not wrap a secret across two (leaks() also unwraps).
    env = {**os.environ, "COLUMNS": "240", "NO_COLOR": "1"}
    try:
        done = subprocess.run([str(INTERPRET), "check-structure", str(structure)], env=env,
                              capture_output=True, text=True, timeout=120,
                              stdin=subprocess.DEVNULL, cwd=tmp_path)
    except subprocess.TimeoutExpired:
        pytest.fail("interpret check-structure did not finish within 120 s")
    problems = watched.violations()
    code = done.returncode
    if code not in EXIT_CODES:
        problems.append(f"the CLI exited with {code} (a signal or a crash), not 0, 1 or 2")
    elif sample.benign and code != 0:
        problems.append(f"a benign structure was {EXIT_CODES[code]}: "
                        f"{masked(done.stdout + done.stderr)}")
    elif code == 0 and not sample.behaves:
        problems.append("the CLI accepted a structure that does not behave")
    output = done.stdout + "\n" + done.stderr
    problems += [f"the output contains {label}" for label in leaks(output)]
    assert not problems, "; ".join(problems)
