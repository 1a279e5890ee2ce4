"""The public surface of interpretrt.policy is exactly what we mean to export."""

from __future__ import annotations

import subprocess
import sys

import interpretrt.policy as policy

EXPECTED = {
    "ArtifactError", "BCConfig", "BatchPolicy", "CodeRejected", "FeatureMLPPolicy", "MLPPolicy",
    "PolicyArtifact", "PolicyError", "PolicyModel", "ProbeResult", "SandboxCrashed",
    "SandboxError", "SandboxLimits", "SandboxMemoryExceeded", "SandboxTimeout",
    "StrategySummary", "Structure", "StructureFailed", "StructureParseError", "StructureReport",
    "TrainResult", "TrainingError", "check_structure", "load_artifact", "load_batch_policy",
    "load_structure", "parse_reply", "parse_source", "run_sandboxed", "save_artifact",
    "summarize", "train", "validate_code",
}


def test_all_is_what_we_mean() -> None:
    assert set(policy.__all__) == EXPECTED
    assert sorted(policy.__all__) == policy.__all__


def test_every_export_resolves() -> None:
    for name in policy.__all__:
        assert getattr(policy, name) is not None, name


def test_parsing_and_validation_do_not_import_torch() -> None:
    code = ("import sys, interpretrt.policy as p; p.parse_reply('[Code]\\nx = 1'); "
            "print('torch' in sys.modules)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            check=True)
    assert result.stdout.strip() == "False"
