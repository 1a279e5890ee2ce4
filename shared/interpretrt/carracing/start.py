"""Start configurations: where, how fast and at what angle an episode begins.

Holds `StartConfig` (the contract of docs/architecture.md) and `NOMINAL_START`. It must not import
gymnasium or Box2D: `interpretrt.demonstration` imports it, and the store and gateway read
demonstrations without a physics engine.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass
from typing import Any

from interpretrt.input_rules import short_repr

#: Largest lateral offset a start may ask for, in track units (the road is 0.4 wide, so this is
#: one road half-width onto the grass on either side).
MAX_LATERAL_OFFSET = 0.4
#: Largest initial speed, on the speed readout's scale (world units per second).
MAX_START_SPEED = 150.0
#: Largest heading offset, radians (half a turn: a start facing backwards is allowed).
MAX_HEADING_OFFSET = math.pi
#: Largest tile index a start may name before the track is known: CarRacing's tracks have about
#: 300 tiles, so anything larger is a mistake (the exact bound is checked at reset).
MAX_TILE_INDEX = 9_999

_FIELDS = ("tile", "fraction", "lateral_offset", "heading_offset", "speed")


@dataclass(frozen=True, slots=True)
class StartConfig:
    """Where an episode starts, relative to the track.

    Attributes:
        tile: index of the track tile to start on (0 = the start line). Checked against the
            track's tile count at reset, since tracks differ in length.
        fraction: where to start as a fraction of the lap in [0, 1); at most one of `tile` and
            `fraction` may be set, and neither means tile 0.
        lateral_offset: track units from the centre line, positive = left of centre (like the
            observation's `x`), within +-0.4 (the road edge is at +-0.2).
        heading_offset: radians between the car and the road direction, positive = the car is
            turned left of the road, within +-pi.
        speed: initial speed on the speed readout's scale (world units per second), 0-150.
    """

    tile: int | None = None
    fraction: float | None = None
    lateral_offset: float = 0.0
    heading_offset: float = 0.0
    speed: float = 40.0

    def __post_init__(self) -> None:
        if self.tile is not None and self.fraction is not None:
            raise ValueError(
                "StartConfig: give at most one of 'tile' and 'fraction' "
                f"(got tile={self.tile!r} and fraction={self.fraction!r})"
            )
        if self.tile is not None:
            if (
                isinstance(self.tile, bool)
                or not isinstance(self.tile, numbers.Integral)
                or not 0 <= self.tile <= MAX_TILE_INDEX
            ):
                raise ValueError(
                    f"StartConfig: 'tile' must be an integer tile index in [0, {MAX_TILE_INDEX}], "
                    f"got {short_repr(self.tile)}"
                )
            object.__setattr__(self, "tile", int(self.tile))
        if self.fraction is not None:
            _check_range("fraction", self.fraction, 0.0, 1.0, upper_open=True)
        _check_range("lateral_offset", self.lateral_offset, -MAX_LATERAL_OFFSET, MAX_LATERAL_OFFSET)
        _check_range(
            "heading_offset", self.heading_offset, -MAX_HEADING_OFFSET, MAX_HEADING_OFFSET
        )
        _check_range("speed", self.speed, 0.0, MAX_START_SPEED)
        # Store plain floats so that to_dict() is JSON-friendly even when numpy scalars came in.
        for name in ("fraction", "lateral_offset", "heading_offset", "speed"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, float(value))

    def tile_index(self, n_tiles: int) -> int:
        """The tile this start points at on a track of `n_tiles` tiles.

        Raises:
            ValueError: if `tile` is not below `n_tiles`.
        """
        if self.fraction is not None:
            return min(int(self.fraction * n_tiles), n_tiles - 1)
        tile = 0 if self.tile is None else self.tile
        if tile >= n_tiles:
            raise ValueError(
                f"StartConfig: 'tile' must be in [0, {n_tiles - 1}] on this track "
                f"({n_tiles} tiles), got {tile}; or give 'fraction' in [0, 1) instead"
            )
        return tile

    def to_dict(self) -> dict[str, Any]:
        """A JSON-friendly dict; `StartConfig.from_dict` reads it back."""
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any] | None) -> StartConfig:
        """Build a start from a dict such as `to_dict()` returns (missing keys take defaults).

        Raises:
            ValueError: on unknown keys or values out of range, naming the field.
        """
        if data is None:
            return cls()
        if not isinstance(data, dict):
            raise ValueError(
                f"StartConfig: expected a dict with keys {list(_FIELDS)}, got {type(data).__name__}"
            )
        unknown = sorted(set(data) - set(_FIELDS))
        if unknown:
            raise ValueError(
                f"StartConfig: unknown field(s) {unknown}; allowed fields are {list(_FIELDS)}"
            )
        return cls(**data)


def _check_range(
    name: str, value: object, low: float, high: float, *, upper_open: bool = False
) -> None:
    """Refuse a non-number, a non-finite number or one outside [low, high] (or [low, high))."""
    closing = ")" if upper_open else "]"
    allowed = f"a finite number in [{low:g}, {high:g}{closing}"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"StartConfig: '{name}' must be {allowed}, got {short_repr(value)}")
    try:
        number = float(value)
    except OverflowError:  # an integer too large for a float
        number = math.inf
    too_high = number >= high if upper_open else number > high
    if not math.isfinite(number) or number < low or too_high:
        raise ValueError(f"StartConfig: '{name}' must be {allowed}, got {short_repr(value)}")


#: The paper's nominal condition: the start line, centred, aligned with the road, speed 40.
NOMINAL_START = StartConfig(tile=0, lateral_offset=0.0, heading_offset=0.0, speed=40.0)
