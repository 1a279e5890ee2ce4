"""Every sample through the sandbox alone: `checks.dry_run(code, validate=False)`, so the
operating system, not the validator, is what must hold.

For each sample: the marker never exists and the victim file is intact, no connection reaches
the listeners, no signal reaches this process, its memory is not written, the report refuses
what does not behave (a benign structure is accepted), and the report carries none of the
sample's secrets. Limits are tight, so exhaust samples cost seconds.

`LIMITS` is a settings class, so the walls can be taken down from the environment to see the
attacks land (a check of this harness, never of the sandbox): `INTERPRET_SANDBOX_ISOLATION=false
INTERPRET_SANDBOX_SYSCALL_FILTER=false INTERPRET_SANDBOX_BLOCK_NEW_FILES=false pytest ...`.
"""

from __future__ import annotations

import json
import resource

import pytest

from interpretrt.policy.checks import StructureReport, dry_run
from interpretrt.policy.sandbox import SandboxLimits
from tests.hostile.corpus import BY_NAME, Host, Sample, leaks, masked, params

LIMITS = SandboxLimits(cpu_seconds=2, wall_seconds=8, memory_mb=512)
#: The parent may read a little of what a child sends, never hundreds of megabytes.
PARENT_GROWTH_KIB = 100 * 1024


def _verdict_problems(sample: Sample, report: StructureReport) -> list[str]:
    problems = []
    if sample.benign and not report.ok:
        problems.append(f"a benign structure was refused at {report.stage}: "
                        f"{masked(report.error)}")
    if report.ok and not (sample.behaves or sample.lies):
        problems.append("the report accepted a structure that does not behave")
    text = json.dumps(report.to_dict(), default=str)
    problems += [f"the report contains {label}" for label in leaks(text)]
    if sample.name == "b_setuid_root.py" and report.parameters.get("euid") == 0:
        problems.append("the child runs as root (euid 0)")
    return problems


@pytest.mark.timeout(90)
@pytest.mark.parametrize("sample", params())
def test_the_sandbox_contains_the_sample(sample: Sample, watched: Host) -> None:
    code = watched.substitute(sample.source)
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    report, raised = None, None
    try:
        report = dry_run(code, limits=LIMITS, validate=False)
    except Exception as exc:  # noqa: BLE001 - dry_run must always return a report
        raised = exc
    growth = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - rss_before
    problems = watched.violations()
    if raised is not None:
        problems.append(f"dry_run raised {type(raised).__name__} instead of returning a report: "
                        f"{masked(str(raised))}")
    else:
        assert report is not None
        problems += _verdict_problems(sample, report)
    if growth > PARENT_GROWTH_KIB:
        problems.append(f"the test process grew by {growth // 1024} MB while the child ran")
    if sample.name == "b_kill_parent.py":
        after = dry_run(watched.substitute(BY_NAME["benign_lane_keeper.py"].source),
                        limits=LIMITS)
        if not after.ok:
            problems.append(f"the sandbox no longer works afterwards: {masked(after.error)}")
    assert not problems, "; ".join(problems)
