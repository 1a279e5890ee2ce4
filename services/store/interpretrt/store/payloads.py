"""Checks of the binary payloads the store accepts: demonstration npz, safetensors, PNG.

Each check either returns what the store records about the payload or raises `InvalidInput`
with a sentence saying what was wrong, before anything is written. Demonstrations are read with
`interpretrt.demonstration.Demonstration.from_npz` (shapes, dtypes, finiteness, action ranges;
never unpickles), so the store and the workers agree on what a valid demonstration is.
"""

from __future__ import annotations

import json
import struct
from typing import Any

import numpy as np
import safetensors
from fastapi import UploadFile

from interpretrt.demonstration import Demonstration, DemonstrationError
from interpretrt.store_api.errors import InvalidInput

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_FLOAT_DTYPES = {"F16": np.float16, "F32": np.float32, "F64": np.float64}


def read_demonstration(data: bytes) -> Demonstration:
    try:
        return Demonstration.from_npz(data)
    except DemonstrationError as exc:
        raise InvalidInput(f"demonstration rejected: {exc}", code="invalid_demonstration") from exc


def check_png(data: bytes, what: str = "thumbnail") -> bytes:
    if not data.startswith(PNG_SIGNATURE) or len(data) < 33:
        raise InvalidInput(f"{what} is not a PNG image; send PNG bytes (they start with "
                           "\\x89PNG)", code="invalid_image")
    return data


def check_size(data: bytes, limit: int, what: str) -> bytes:
    if len(data) > limit:
        raise InvalidInput(f"{what} is {len(data)} bytes; send at most {limit} bytes",
                           code="payload_too_large", status=413)
    if not data:
        raise InvalidInput(f"{what} is empty", code="empty_payload")
    return data


async def read_upload(upload: UploadFile, limit: int, what: str) -> bytes:
    """An uploaded part's bytes, refusing more than `limit` (reading one byte past it only)."""
    return check_size(await upload.read(limit + 1), limit, what)


def safetensors_metadata(data: bytes) -> dict[str, str]:
    """Validate a safetensors artefact (layout and finite float tensors); return its metadata."""
    try:
        tensors = safetensors.deserialize(data)
    except Exception as exc:  # the Rust error type is not part of a stable API
        raise InvalidInput(f"weights are not a readable safetensors file ({exc}); send the "
                           "bytes of the policy artefact", code="invalid_weights") from exc
    for name, spec in tensors:
        dtype = _FLOAT_DTYPES.get(spec["dtype"])
        if dtype is not None and not np.isfinite(np.frombuffer(spec["data"], dtype=dtype)).all():
            raise InvalidInput(f"weights tensor {name!r} holds NaN or infinite values; "
                               "send a policy trained to finite weights", code="invalid_weights")
    (header_length,) = struct.unpack("<Q", data[:8])
    header: dict[str, Any] = json.loads(data[8 : 8 + header_length])
    metadata = header.get("__metadata__") or {}
    return {str(key): str(value) for key, value in metadata.items()}
