"""The demonstration format: one driven episode as arrays plus metadata, npz on the wire.

Holds `Demonstration`, `DemonstrationError`, `stack_demonstrations` and the limits a demonstration
must respect. A demonstration is what a person (or a scripted teacher) drove: per decision step the
observation it saw (`tiles`, `indicators`) and the action it took.

On the wire a demonstration is an `.npz` archive (``numpy.savez_compressed``) holding three float32
arrays ``tiles`` (T, 8, 7), ``indicators`` (T, 7), ``actions`` (T, 3) and one 0-d unicode array
``metadata``: a JSON object with ``format``, ``version``, ``track_seed``, ``start`` (a
`StartConfig` dict), ``source`` and ``metrics``. Reading never unpickles.

This module must not import gymnasium, Box2D or torch: the store and the gateway read and check
demonstrations without a physics engine.
"""

from __future__ import annotations

import io
import json
import math
import struct
import tokenize
import zipfile
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from interpretrt.carracing.spaces import (
    ACTION_HIGH,
    ACTION_LOW,
    ACTION_NAMES,
    N_ACTIONS,
    N_INDICATORS,
    N_TILE_FEATURES,
    N_TILES_AHEAD,
)
from interpretrt.carracing.start import StartConfig
from interpretrt.input_rules import (
    check_json_value,
    loads_json,
    plain_text_problem,
    short_repr,
)

FORMAT_NAME = "interpretrt.demonstration"
FORMAT_VERSION = 1
#: Most decision steps one demonstration may hold: 4000 steps at 25 Hz is 160 s of driving, four
#: times an evaluation episode (1000 steps).
MAX_DEMONSTRATION_STEPS = 4000
#: Largest npz payload accepted (a full-length demonstration is about 1 MB uncompressed).
MAX_NPZ_BYTES = 8 * 1024 * 1024
#: Largest total uncompressed size of the archive's members (guards against zip bombs).
MAX_UNCOMPRESSED_BYTES = 16 * 1024 * 1024
_ARRAYS = ("tiles", "indicators", "actions")
_MAX_SOURCE_LENGTH = 100
#: Largest track seed (the simulator's range, and what a 32-bit column holds).
MAX_TRACK_SEED = 2**31 - 1
#: Deepest nesting of the JSON metadata (its `metrics` are a flat object of numbers).
MAX_METADATA_DEPTH = 8
#: What reading a broken or hostile archive may raise, besides `ValueError` and `OSError`.
#: (numpy parses a header with `tokenize` and `ast.literal_eval`: SyntaxError, TokenError.)
_ARCHIVE_ERRORS = (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error, struct.error,
                   NotImplementedError, RuntimeError, TypeError, OverflowError, KeyError,
                   SyntaxError, tokenize.TokenError, RecursionError)


class DemonstrationError(ValueError):
    """A demonstration that cannot be used; the message says what was wrong and what to send."""


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One demonstrated episode on one track.

    Attributes:
        track_seed: the seed the track was generated from (`env.reset(seed=track_seed)`).
        start: where the episode started.
        tiles: float32 (T, 8, 7), the observation's tiles at each decision step.
        indicators: float32 (T, 7), the observation's indicators at each step.
        actions: float32 (T, 3), the action taken at each step (steer in [-1, 1], gas and brake
            in [0, 1]).
        source: who drove: ``"human"`` or ``"teacher:<name>"``.
        metrics: the episode metrics (`info["metrics"]`) if the episode ended, else None.

    Construction validates everything `from_npz` validates; arrays of another float dtype are
    converted to float32.
    """

    track_seed: int
    start: StartConfig
    tiles: np.ndarray
    indicators: np.ndarray
    actions: np.ndarray
    source: str
    metrics: dict[str, Any] | None = None

    def __post_init__(self) -> None:
        for name in _ARRAYS:
            object.__setattr__(self, name, _as_float32(name, getattr(self, name)))
        _check_track_seed(self.track_seed)
        if not isinstance(self.start, StartConfig):
            raise DemonstrationError(
                f"start must be a StartConfig, got {type(self.start).__name__}"
            )
        _check_source(self.source)
        _check_metrics(self.metrics)
        _check_arrays(self.tiles, self.indicators, self.actions)

    def __len__(self) -> int:
        return int(self.actions.shape[0])

    def metadata(self) -> dict[str, Any]:
        """The JSON metadata stored beside the arrays."""
        return {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "track_seed": int(self.track_seed),
            "start": self.start.to_dict(),
            "source": self.source,
            "metrics": self.metrics,
        }

    def to_npz(self) -> bytes:
        """Serialise to the npz wire format (compressed, no pickles)."""
        buffer = io.BytesIO()
        np.savez_compressed(
            buffer,
            tiles=self.tiles,
            indicators=self.indicators,
            actions=self.actions,
            metadata=np.array(json.dumps(self.metadata())),
        )
        return buffer.getvalue()

    @classmethod
    def from_npz(cls, data: bytes) -> Demonstration:
        """Read and validate a demonstration sent as npz bytes.

        Raises:
            DemonstrationError: if the bytes are not such an archive or any part is invalid.
        """
        if not isinstance(data, bytes | bytearray | memoryview):
            raise DemonstrationError(f"expected npz bytes, got {type(data).__name__}")
        if len(data) > MAX_NPZ_BYTES:
            raise DemonstrationError(
                f"demonstration is {len(data)} bytes; send at most {MAX_NPZ_BYTES} bytes "
                f"(at most {MAX_DEMONSTRATION_STEPS} steps)"
            )
        arrays, metadata = _read_archive(bytes(data))
        for name in _ARRAYS:
            if arrays[name].dtype != np.float32:
                raise DemonstrationError(
                    f"array '{name}' has dtype {arrays[name].dtype}; send float32"
                )
        start = _read_start(metadata.get("start"))
        return cls(
            track_seed=metadata.get("track_seed"),  # type: ignore[arg-type]  # __post_init__ checks it
            start=start,
            tiles=arrays["tiles"],
            indicators=arrays["indicators"],
            actions=arrays["actions"],
            source=metadata.get("source"),  # type: ignore[arg-type]  # __post_init__ checks it
            metrics=metadata.get("metrics"),
        )


def stack_demonstrations(
    demos: Sequence[Demonstration],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Concatenate demonstrations into training arrays.

    Returns:
        ``(tiles (N, 8, 7), indicators (N, 7), actions (N, 3))``, float32, N the total step count.

    Raises:
        DemonstrationError: if `demos` is empty.
    """
    if len(demos) == 0:
        raise DemonstrationError("no demonstrations to stack; mark at least one as used")
    tiles = np.concatenate([d.tiles for d in demos], axis=0)
    indicators = np.concatenate([d.indicators for d in demos], axis=0)
    actions = np.concatenate([d.actions for d in demos], axis=0)
    return tiles, indicators, actions


def _read_archive(data: bytes) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Open the npz safely and return its three arrays and the parsed metadata."""
    _check_members(data)
    try:
        archive = np.load(io.BytesIO(data), allow_pickle=False)
    except _ARCHIVE_ERRORS as error:
        raise DemonstrationError(
            f"not a readable npz archive ({error}); send the bytes of numpy.savez with arrays "
            "tiles, indicators, actions and a JSON string 'metadata'"
        ) from error
    if not isinstance(archive, np.lib.npyio.NpzFile):
        raise DemonstrationError("got a single .npy array; send an npz archive (numpy.savez)")
    with archive:
        expected = {*_ARRAYS, "metadata"}
        names = set(archive.files)
        if names != expected:
            raise DemonstrationError(
                f"npz holds {sorted(names)}; send exactly {sorted(expected)}"
            )
        try:
            arrays = {name: archive[name] for name in expected}
        except _ARCHIVE_ERRORS as error:
            raise DemonstrationError(
                f"an array in the npz cannot be read without pickles ({error}); "
                "send plain float32 arrays"
            ) from error
    return arrays, _parse_metadata(arrays.pop("metadata"))


def _check_members(data: bytes) -> None:
    """Refuse an archive that expands too far, or whose `.npy` headers declare arrays larger than
    the bytes they come with: numpy allocates the declared shape before it reads a byte, so a
    40-byte header asking for (2**40, 8, 7) must be refused here, unread."""
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            members = archive.infolist()
            total = sum(info.file_size for info in members)
            if total > MAX_UNCOMPRESSED_BYTES:
                raise DemonstrationError(
                    f"npz members expand to {total} bytes; send at most "
                    f"{MAX_UNCOMPRESSED_BYTES} (at most {MAX_DEMONSTRATION_STEPS} steps)"
                )
            for info in members:
                if info.filename.endswith(".npy"):
                    _check_npy_header(archive, info)
    except DemonstrationError:
        raise
    except _ARCHIVE_ERRORS as error:
        raise DemonstrationError(
            f"not a readable npz archive ({error}); send the bytes written by numpy.savez with "
            "arrays tiles, indicators, actions and a JSON string 'metadata'"
        ) from error


def _check_npy_header(archive: zipfile.ZipFile, info: zipfile.ZipInfo) -> None:
    name = info.filename[: -len(".npy")]
    with archive.open(info) as member:
        version = np.lib.format.read_magic(member)
        if version == (1, 0):
            shape, _, dtype = np.lib.format.read_array_header_1_0(member)
        elif version == (2, 0):
            shape, _, dtype = np.lib.format.read_array_header_2_0(member)
        else:
            raise DemonstrationError(
                f"array '{name}' is in .npy format {version[0]}.{version[1]}; send what "
                "numpy.savez writes (format 1.0)"
            )
    if dtype.hasobject:
        raise DemonstrationError(f"array '{name}' holds Python objects, which cannot be read "
                                 "without pickles; send plain float32 arrays and a unicode "
                                 "metadata string")
    declared = math.prod(int(size) for size in shape) * dtype.itemsize
    if declared > info.file_size:
        raise DemonstrationError(
            f"array '{name}' declares shape {_short_shape(shape)} of {dtype} "
            f"({declared} bytes) but its member holds {info.file_size} bytes; send the arrays "
            "numpy.savez wrote, unchanged"
        )


def _short_shape(shape: tuple[int, ...]) -> str:
    text = str(tuple(shape))
    return text if len(text) <= 80 else text[:77] + "..."


def _parse_metadata(raw: np.ndarray) -> dict[str, Any]:
    if raw.shape != () or raw.dtype.kind != "U":
        raise DemonstrationError(
            f"'metadata' must be a 0-d unicode array holding a JSON object, got dtype "
            f"{raw.dtype} shape {raw.shape}"
        )
    try:
        metadata = loads_json(str(raw), max_depth=MAX_METADATA_DEPTH)
    except ValueError as error:
        raise DemonstrationError(f"'metadata' is not valid JSON: {error}") from error
    if not isinstance(metadata, dict):
        raise DemonstrationError("'metadata' must be a JSON object")
    if metadata.get("format") != FORMAT_NAME:
        raise DemonstrationError(
            f"metadata 'format' is {metadata.get('format')!r}; send {FORMAT_NAME!r}"
        )
    if metadata.get("version") != FORMAT_VERSION:
        raise DemonstrationError(
            f"metadata 'version' is {metadata.get('version')!r}; this server reads version "
            f"{FORMAT_VERSION}"
        )
    return metadata


def _read_start(raw: object) -> StartConfig:
    if not isinstance(raw, dict):
        raise DemonstrationError(
            "metadata 'start' must be an object with the StartConfig fields "
            "(tile, fraction, lateral_offset, heading_offset, speed)"
        )
    try:
        return StartConfig.from_dict(raw)
    except (ValueError, TypeError) as error:
        raise DemonstrationError(f"metadata 'start' is invalid: {error}") from error


def _as_float32(name: str, value: object) -> np.ndarray:
    array = np.asarray(value)
    if array.dtype.kind not in "fiu":
        raise DemonstrationError(
            f"array '{name}' has dtype {array.dtype}; send float32 numbers"
        )
    return np.ascontiguousarray(array, dtype=np.float32)


def _check_track_seed(seed: object) -> None:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) \
            or not 0 <= int(seed) <= MAX_TRACK_SEED:
        raise DemonstrationError(
            f"track_seed must be an integer in [0, {MAX_TRACK_SEED}], got {short_repr(seed)}"
        )


def _check_source(source: object) -> None:
    if not isinstance(source, str) or not source.strip() or len(source) > _MAX_SOURCE_LENGTH:
        raise DemonstrationError(
            f"source must be a non-empty string of at most {_MAX_SOURCE_LENGTH} characters "
            f"such as 'human' or 'teacher:expert', got {short_repr(source)}"
        )
    problem = plain_text_problem(source)
    if problem is not None:
        raise DemonstrationError(f"source {problem}")


def _check_metrics(metrics: object) -> None:
    if metrics is None:
        return
    if not isinstance(metrics, dict):
        raise DemonstrationError(
            f"metrics must be an object (the episode metrics) or null, got {type(metrics).__name__}"
        )
    try:
        json.dumps(metrics, allow_nan=False)
        check_json_value(metrics, max_depth=MAX_METADATA_DEPTH - 1, plain_strings=True)
    except (TypeError, ValueError, RecursionError) as error:
        raise DemonstrationError(
            f"metrics must be JSON-serialisable with finite numbers and plain strings: {error}"
        ) from error


def _check_arrays(tiles: np.ndarray, indicators: np.ndarray, actions: np.ndarray) -> None:
    """Shapes agree, 1 <= T <= the maximum, all finite, observations and actions in range."""
    if actions.ndim != 2 or actions.shape[1] != N_ACTIONS:
        raise DemonstrationError(f"actions must have shape (T, {N_ACTIONS}), got {actions.shape}")
    steps = actions.shape[0]
    if steps < 1:
        raise DemonstrationError("demonstration is empty; send at least one step")
    if steps > MAX_DEMONSTRATION_STEPS:
        raise DemonstrationError(
            f"demonstration has {steps} steps; send at most {MAX_DEMONSTRATION_STEPS} "
            "(split a longer drive into several demonstrations)"
        )
    if tiles.shape != (steps, N_TILES_AHEAD, N_TILE_FEATURES):
        raise DemonstrationError(
            f"tiles must have shape ({steps}, {N_TILES_AHEAD}, {N_TILE_FEATURES}) to match the "
            f"{steps} actions, got {tiles.shape}"
        )
    if indicators.shape != (steps, N_INDICATORS):
        raise DemonstrationError(
            f"indicators must have shape ({steps}, {N_INDICATORS}) to match the {steps} "
            f"actions, got {indicators.shape}"
        )
    for name, array in (("tiles", tiles), ("indicators", indicators), ("actions", actions)):
        bad = ~np.isfinite(array)
        if bad.any():
            step = int(np.argwhere(bad)[0][0])
            raise DemonstrationError(
                f"array '{name}' holds a non-finite value (first at step {step}); "
                "send finite numbers only"
            )
    for name, array in (("tiles", tiles), ("indicators", indicators)):
        if np.abs(array).max() > 1.0:
            raise DemonstrationError(
                f"array '{name}' has values outside [-1, 1]; send the environment's "
                "observations unchanged (they are clipped into [-1, 1])"
            )
    for index, component in enumerate(ACTION_NAMES):
        column = actions[:, index]
        low, high = float(ACTION_LOW[index]), float(ACTION_HIGH[index])
        outside = (column < low) | (column > high)
        if outside.any():
            step = int(np.argmax(outside))
            raise DemonstrationError(
                f"action component '{component}' is {float(column[step]):g} at step {step}; "
                f"it must lie in [{low:g}, {high:g}]"
            )

