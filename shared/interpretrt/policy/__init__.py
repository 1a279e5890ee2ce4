"""The policy package: structures, validation, the sandbox, the runtime, behaviour cloning.

The public names are re-exported here and listed in `__all__`. Parsing, validation and the
errors are light and imported at once; everything that needs torch is imported on first use
(`interpretrt.policy.train` loads `interpretrt.policy.training`), so a service that only parses
and validates replies never pays torch's import.
"""

from __future__ import annotations

import importlib
from typing import Any

from interpretrt.policy.errors import (
    ArtifactError,
    CodeRejected,
    PolicyError,
    SandboxCrashed,
    SandboxError,
    SandboxMemoryExceeded,
    SandboxTimeout,
    StructureFailed,
    StructureParseError,
    TrainingError,
)
from interpretrt.policy.structure import Structure, parse_reply, parse_source
from interpretrt.policy.validation import validate_code

# Public name -> the module that holds it; imported when first asked for.
_LAZY: dict[str, str] = {
    "SandboxLimits": "sandbox",
    "run_sandboxed": "sandbox",
    "StructureReport": "checks",
    "ProbeResult": "checks",
    "check_structure": "checks",
    "BCConfig": "training",
    "TrainResult": "training",
    "train": "training",
    "BatchPolicy": "runtime",
    "load_batch_policy": "loading",
    "load_structure": "runtime",
    "PolicyModel": "runtime",
    "MLPPolicy": "models",
    "FeatureMLPPolicy": "models",
    "PolicyArtifact": "artifact",
    "save_artifact": "artifact",
    "load_artifact": "artifact",
    "StrategySummary": "summary",
    "summarize": "summary",
}

__all__ = [
    "ArtifactError",
    "BCConfig",
    "BatchPolicy",
    "CodeRejected",
    "FeatureMLPPolicy",
    "MLPPolicy",
    "PolicyArtifact",
    "PolicyError",
    "PolicyModel",
    "ProbeResult",
    "SandboxCrashed",
    "SandboxError",
    "SandboxLimits",
    "SandboxMemoryExceeded",
    "SandboxTimeout",
    "StrategySummary",
    "Structure",
    "StructureFailed",
    "StructureParseError",
    "StructureReport",
    "TrainResult",
    "TrainingError",
    "check_structure",
    "load_artifact",
    "load_batch_policy",
    "load_structure",
    "parse_reply",
    "parse_source",
    "run_sandboxed",
    "save_artifact",
    "summarize",
    "train",
    "validate_code",
]


def __getattr__(name: str) -> Any:
    module_name = _LAZY.get(name)
    if module_name is None:
        raise AttributeError(f"module 'interpretrt.policy' has no attribute {name!r}")
    module = importlib.import_module(f"interpretrt.policy.{module_name}")
    value = getattr(module, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
