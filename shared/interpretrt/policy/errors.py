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
        ├── SandboxProtocolError     it sent something that is not a valid message
        └── StructureFailed          the structure's own code raised an exception

A child never sends the text of an error: it sends a code from `CHILD_MESSAGES` with typed
parameters (numbers, identifiers, shapes), and the parent writes the sentence from its own
template (`from_child`). So nothing a structure prints, raises or reads reaches a person or
the LLM's repair prompt.
"""

from __future__ import annotations

import re
from typing import Any


class PolicyError(Exception):
    """Base of every error this package raises on purpose.

    `code` and `params` are set on errors made by `reportable`: what a sandbox child sends.
    """

    code: str | None = None
    params: dict[str, Any] | None = None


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


class SandboxProtocolError(SandboxError):
    """The child sent a message that is not in the wire format or does not fit its schema."""


class StructureFailed(SandboxError):
    """The structure's code raised an exception while it ran in the child.

    `line` (1-based, in the structure's code) and `error_class` (a built-in exception's name, or
    None) are what the child reported; callers that hold the code can quote that line.
    """

    line: int | None = None
    error_class: str | None = None


# What a sandbox child may report, by code: the error class and the sentence's template.
CHILD_MESSAGES: dict[str, tuple[type[PolicyError], str]] = {
    "structure.no_class": (
        StructureFailed, "The code did not define a class `{class_name}(nn.Module)`."),
    "structure.not_tensor": (
        StructureFailed, "The structure's forward returned a {type_name}, not a tensor."),
    "structure.bad_output": (
        StructureFailed, "The structure's forward does not return {want} for a batch (B, 8, 7), "
        "(B, 7), nor {one} for one sample (it returned shape {shape})."),
    "drive.bad_action": (
        StructureFailed, "While driving, the policy returned actions that are not a finite "
        "(steer, gas, brake) triple for every state; look for a division by zero or a log of "
        "zero."),
    "training.diverged": (
        TrainingError, "Training diverged: the loss became NaN or infinite at batch {batch}; "
        "the structure's output may blow up."),
    "training.too_slow": (
        TrainingError, "This structure is too slow to train: {seconds_per_batch:.2f} s per "
        "batch, so {n_batches} batches would take about {projected_s:.0f} s (the limit is "
        "{budget_s:.0f} s); simplify its forward."),
    "training.batch_too_slow": (
        TrainingError, "This structure is too slow to train: one batch took {seconds:.1f} s "
        "(the limit is {limit_s:.1f} s a batch); simplify its forward."),
    "training.needs_code": (
        TrainingError, "Training a {kind} policy needs its structure code."),
}
_PARAM_NAME = re.compile(r"^[a-z_]{1,32}$")
_PARAM_TEXT = re.compile(r"^[A-Za-z_][A-Za-z0-9_.]{0,63}$|^\([0-9, BF]{0,40}\)$")


def reportable(code: str, **params: Any) -> PolicyError:
    """The error `code` with its sentence, carrying what a child sends of it."""
    error_class, template = CHILD_MESSAGES[code]
    error = error_class(template.format(**params))
    error.code, error.params = code, params
    return error


def from_child(code: Any, params: Any) -> PolicyError | None:
    """Rebuild an error a child reported, or None if the code or a parameter is not valid."""
    if not isinstance(code, str) or code not in CHILD_MESSAGES or not isinstance(params, dict):
        return None
    if len(params) > 8 or not all(_param_ok(key, value) for key, value in params.items()):
        return None
    try:
        return reportable(code, **params)
    except (KeyError, ValueError, TypeError, IndexError):
        return None


def _param_ok(key: Any, value: Any) -> bool:
    if not (isinstance(key, str) and _PARAM_NAME.match(key)):
        return False
    if isinstance(value, bool):
        return True
    if isinstance(value, int | float):
        return abs(value) < 1e12 if value == value else False  # no NaN in a sentence
    return isinstance(value, str) and _PARAM_TEXT.match(value) is not None
