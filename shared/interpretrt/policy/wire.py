"""The one format a sandbox child may send its parent: JSON plus raw arrays. Never a pickle.

A child runs code an LLM wrote, so everything it sends is hostile data. A message is

    b"IPW1" | header length (u32, little endian) | header (UTF-8 JSON) | blob 0 | blob 1 | ...

The header is `{"type": ..., "body": ..., "blobs": [...]}`. The body is a JSON tree in which
`{"$blob": i}` stands for blob i; each blob is described in `blobs` as raw bytes
(`{"kind": "bytes", "nbytes": n}`) or a numeric array (`{"kind": "array", "dtype": "float32",
"shape": [...]}`) of a dtype in `DTYPES`. Decoding checks every length, count, depth and dtype
and builds only plain values, bytes and numpy arrays: nothing in a message can name code to run.

What a value *means* is checked next, by the caller's schema (`parse`): a pydantic type in strict
mode, with `array(...)` and `Name` for the fields a child fills in.
"""

from __future__ import annotations

import json
import math
import re
import struct
from collections.abc import Callable
from functools import partial
from typing import Annotated, Any, TypeVar

import numpy as np
from pydantic import PlainValidator, StringConstraints, TypeAdapter, ValidationError

MAGIC = b"IPW1"
MAX_HEADER_BYTES = 16 * 1024 * 1024
MAX_BLOBS = 4096
MAX_DEPTH = 32
MAX_NDIM = 8
DTYPES = frozenset({"float32", "float64", "int8", "int16", "int32", "int64", "uint8", "bool"})
MESSAGE_TYPES = frozenset({"result", "progress", "error"})
_HEADER = struct.Struct("<4sI")

T = TypeVar("T")


class WireError(ValueError):
    """A message that is not in the wire format, or a value that does not fit its schema."""


# --- encoding (the child's side) -------------------------------------------------------------


def encode(message_type: str, body: Any) -> bytes:
    """One message: `body` may hold None, bool, int, float, str, lists, tuples, str-keyed dicts,
    bytes and numpy arrays (and numpy scalars, sent as plain numbers)."""
    blobs: list[bytes] = []
    described: list[dict[str, Any]] = []
    tree = _to_tree(body, blobs, described, 0)
    header = json.dumps({"type": message_type, "body": tree, "blobs": described},
                        separators=(",", ":")).encode()
    return b"".join([_HEADER.pack(MAGIC, len(header)), header, *blobs])


def _to_tree(value: Any, blobs: list[bytes], described: list[dict[str, Any]], depth: int) -> Any:
    if depth > MAX_DEPTH:
        raise WireError(f"a value nests deeper than {MAX_DEPTH} levels")
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, bytes | bytearray | memoryview):
        blobs.append(bytes(value))
        described.append({"kind": "bytes", "nbytes": len(blobs[-1])})
        return {"$blob": len(blobs) - 1}
    if isinstance(value, np.ndarray):
        array = np.ascontiguousarray(value)
        if array.dtype.name not in DTYPES:
            raise WireError(f"arrays of dtype {array.dtype.name} cannot be sent")
        blobs.append(array.tobytes())
        described.append({"kind": "array", "dtype": array.dtype.name,
                          "shape": list(array.shape)})
        return {"$blob": len(blobs) - 1}
    if isinstance(value, list | tuple):
        return [_to_tree(item, blobs, described, depth + 1) for item in value]
    if isinstance(value, dict):
        if not all(isinstance(key, str) for key in value):
            raise WireError("dict keys must be strings")
        return {key: _to_tree(item, blobs, described, depth + 1) for key, item in value.items()}
    raise WireError(f"a {type(value).__name__} cannot be sent; send numbers, text or arrays")


# --- decoding (the parent's side) ------------------------------------------------------------


def decode(data: bytes) -> tuple[str, Any]:
    """(message type, body) of one message; `WireError` for anything malformed."""
    if len(data) < _HEADER.size:
        raise WireError("the message is shorter than its header")
    magic, length = _HEADER.unpack_from(data)
    if magic != MAGIC:
        raise WireError("the message does not start with the wire format's magic")
    if length > MAX_HEADER_BYTES or _HEADER.size + length > len(data):
        raise WireError("the message's header is truncated or too large")
    header = _parse_json(data[_HEADER.size : _HEADER.size + length])
    if not isinstance(header, dict) or set(header) != {"type", "body", "blobs"}:
        raise WireError("the header must hold exactly type, body and blobs")
    if header["type"] not in MESSAGE_TYPES:
        raise WireError("unknown message type")
    blobs = _cut_blobs(header["blobs"], memoryview(data)[_HEADER.size + length :])
    return header["type"], _from_tree(header["body"], blobs, 0)


def _parse_json(raw: bytes) -> Any:
    try:
        return json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as error:
        raise WireError(f"the header is not valid JSON ({type(error).__name__})") from None


def _cut_blobs(described: Any, rest: memoryview) -> list[Any]:
    if not isinstance(described, list) or len(described) > MAX_BLOBS:
        raise WireError("the blob list is malformed or too long")
    blobs: list[Any] = []
    offset = 0
    for spec in described:
        nbytes, make = _blob_spec(spec)
        if offset + nbytes > len(rest):
            raise WireError("a blob runs past the end of the message")
        blobs.append(make(bytes(rest[offset : offset + nbytes])))
        offset += nbytes
    if offset != len(rest):
        raise WireError("the message has bytes after its last blob")
    return blobs


def _blob_spec(spec: Any) -> tuple[int, Callable[[bytes], Any]]:
    if not isinstance(spec, dict):
        raise WireError("a blob description must be an object")
    if spec.get("kind") == "bytes" and set(spec) == {"kind", "nbytes"}:
        nbytes = spec["nbytes"]
        if not _is_count(nbytes):
            raise WireError("a bytes blob needs a whole, non-negative nbytes")
        return nbytes, bytes
    if spec.get("kind") == "array" and set(spec) == {"kind", "dtype", "shape"}:
        dtype, shape = spec["dtype"], spec["shape"]
        if dtype not in DTYPES or not isinstance(shape, list) or len(shape) > MAX_NDIM or not all(
            _is_count(n) for n in shape
        ):
            raise WireError("an array blob has an unknown dtype or a malformed shape")
        nbytes = math.prod(shape) * np.dtype(dtype).itemsize
        return nbytes, partial(_array, dtype, tuple(shape))
    raise WireError("a blob must be of kind bytes or array")


def _array(dtype: str, shape: tuple[int, ...], raw: bytes) -> np.ndarray:
    return np.frombuffer(raw, dtype=dtype).reshape(shape).copy()


def _is_count(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and 0 <= value < 2**40


def _from_tree(node: Any, blobs: list[Any], depth: int) -> Any:
    if depth > MAX_DEPTH:
        raise WireError(f"the body nests deeper than {MAX_DEPTH} levels")
    if isinstance(node, list):
        return [_from_tree(item, blobs, depth + 1) for item in node]
    if isinstance(node, dict):
        if set(node) == {"$blob"}:
            index = node["$blob"]
            if not (_is_count(index) and index < len(blobs)):
                raise WireError("a blob reference points at no blob")
            return blobs[index]
        return {key: _from_tree(item, blobs, depth + 1) for key, item in node.items()}
    return node


# --- schemas ---------------------------------------------------------------------------------

_ADAPTERS: dict[Any, TypeAdapter[Any]] = {}


def parse(schema: Any, value: Any) -> Any:
    """`value` checked against `schema` (any type pydantic accepts) in strict mode."""
    adapter = _ADAPTERS.get(schema)
    if adapter is None:
        adapter = _ADAPTERS[schema] = TypeAdapter(schema)
    try:
        return adapter.validate_python(value, strict=True)
    except ValidationError as error:
        where = ", ".join(".".join(str(p) for p in e["loc"]) or "(top)" for e in error.errors())
        raise WireError(f"the result does not fit its schema (at {where[:200]})") from None


def _check_array(dtype: str, shape: tuple[int | None, ...] | None, value: Any) -> np.ndarray:
    if not isinstance(value, np.ndarray) or value.dtype.name != dtype:
        raise ValueError(f"expected a {dtype} array")
    if shape is not None and (value.ndim != len(shape) or any(
        want is not None and got != want for got, want in zip(value.shape, shape, strict=True)
    )):
        raise ValueError(f"expected an array of shape {shape}, not {value.shape}")
    return value


def array(dtype: str, shape: tuple[int | None, ...] | None = None) -> Any:
    """A schema field for a numpy array of `dtype`; `shape` may use None for any length."""
    return Annotated[np.ndarray, PlainValidator(partial(_check_array, dtype, shape))]


# Names a child reports (parameters, exception classes): identifiers, never free text.
NAME_PATTERN = r"^[A-Za-z_][A-Za-z0-9_.]{0,99}$"
Name = Annotated[str, StringConstraints(pattern=NAME_PATTERN)]
_NAME = re.compile(NAME_PATTERN)


def is_name(value: Any) -> bool:
    return isinstance(value, str) and _NAME.match(value) is not None
