"""The errors of the policy package, in one place.

Every message is meant for a person who does not read Python: it says what was wrong and, where
there is one, what to send instead.

    PolicyError
    ├── StructureParseError      an LLM reply had no code to run
    ├── CodeRejected             the validator refused the code (one sentence, with the line)
    ├── ArtifactError            a policy artefact file is malformed or of the wrong kind
    ├── TrainingError            the demonstrations or the config cannot be trained on
    └── SandboxError             the sandboxed child did not return a result
        ├── SandboxTimeout           it ran past its wall-clock or CPU-time limit
        ├── SandboxMemoryExceeded    it asked for more memory than its limit
        ├── SandboxCrashed           it died (a signal, exit(), a native crash)
        └── StructureFailed          the structure's own code raised an exception
"""

from __future__ import annotations


class PolicyError(Exception):
    """Base of every error this package raises on purpose."""


class StructureParseError(PolicyError, ValueError):
    """The reply could not be read as a structure (no `[Code]` section and no code block)."""


class CodeRejected(PolicyError, ValueError):
    """The structure's code failed the allow-list check; `line` is 1-based or None."""

    def __init__(self, message: str, line: int | None = None) -> None:
        super().__init__(message)
        self.line = line


class ArtifactError(PolicyError, ValueError):
    """A policy artefact is not one of ours, is truncated, or lacks what its kind needs."""


class TrainingError(PolicyError, ValueError):
    """Training cannot start: no demonstrations, bad shapes, or a bad config."""


class SandboxError(PolicyError, RuntimeError):
    """The sandboxed call did not return a result."""


class SandboxTimeout(SandboxError):
    """The child ran past its wall-clock or CPU-time limit and was stopped."""


class SandboxMemoryExceeded(SandboxError):
    """The child asked for more memory than its limit allows."""


class SandboxCrashed(SandboxError):
    """The child died without reporting (a signal, a call to exit(), a native crash)."""


class StructureFailed(SandboxError):
    """The structure's code raised an exception while it ran in the child."""
