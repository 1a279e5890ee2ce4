"""A policy artefact's header, read without torch: the one parser of the format's metadata.

A safetensors file starts with an 8-byte little-endian length and that many bytes of JSON, whose
`__metadata__` holds our string fields (`artifact` lists them). `artifact` reads whole files with
it; the gateway reads the strategy's sections and parameters with it and never imports torch nor
touches the tensors.
"""

from __future__ import annotations

import json
import struct
from typing import Any

from interpretrt.policy.errors import ArtifactError

FORMAT = "interpret-policy/1"
#: The metadata fields that hold JSON (the rest are plain strings).
JSON_KEYS = ("sections", "config", "loss_curve", "initial_params", "learned_params")
MAX_HEADER_BYTES = 16 * 1024 * 1024


def read_metadata(data: bytes) -> dict[str, str]:
    """The header's `__metadata__`, checked to be one of our policy files."""
    if len(data) < 8:
        raise ArtifactError("The policy file is too short to be a safetensors file.")
    (length,) = struct.unpack("<Q", data[:8])
    if length > MAX_HEADER_BYTES or 8 + length > len(data):
        raise ArtifactError("The policy file's header is truncated or too large; send the "
                            "whole .safetensors file.")
    try:
        header = json.loads(data[8 : 8 + length])
    except (UnicodeDecodeError, json.JSONDecodeError):
        raise ArtifactError("The policy file's header is not valid JSON.") from None
    metadata = header.get("__metadata__") if isinstance(header, dict) else None
    if not isinstance(metadata, dict) or metadata.get("format") != FORMAT:
        raise ArtifactError(f"This safetensors file is not an InterPReT policy (no "
                            f"format {FORMAT!r} in its metadata).")
    return metadata


def artifact_header(data: bytes) -> dict[str, Any]:
    """The metadata with its JSON fields decoded (an absent or null one as {} or []);
    `ArtifactError` (a ValueError) if the bytes are not one of our policy files."""
    decoded: dict[str, Any] = dict(read_metadata(data))
    for key in JSON_KEYS:
        try:
            value = json.loads(decoded.get(key) or "null")
        except json.JSONDecodeError:
            raise ArtifactError(f"The policy file's {key!r} is not valid JSON.") from None
        decoded[key] = value or ([] if key == "loss_curve" else {})
    return decoded
