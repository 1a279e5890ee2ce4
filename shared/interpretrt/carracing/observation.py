"""The structured observation: its slot table (as data), the per-step builder, synthetic states.

Holds `ObservationSlot`, `TILE_SLOTS`, `INDICATOR_SLOTS`, the track-unit constants,
`ObservationBuilder` (turns the car's state and a `TrackGeometry` into ``tiles`` (8, 7) and
``indicators`` (7,)), `synthetic_observation` (a plausible observation on a straight or evenly
curved road, no simulator needed) and `slot_table_markdown` (the docs page's table).

Sign conventions, everywhere: lateral quantities are positive to the LEFT except the tile's `x`,
which is positive when the car is left of the tile centre (the tile lies to the car's right), as
the paper's prompt defines it; angles are positive counter-clockwise (to the left); the steering
readout follows the action (positive = right).

The builder costs a few tens of microseconds: it slices preallocated, wrap-padded arrays around the
last nearest tile instead of searching the whole track. This module imports numpy only.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from interpretrt.carracing.spaces import N_INDICATORS, N_TILE_FEATURES, N_TILES_AHEAD
from interpretrt.carracing.track import (
    TILE_SPACING,
    TRACK_DETAIL_STEP_WORLD,
    TRACK_HALF_WIDTH,
    TRACK_TURN_RATE,
    WORLD_PER_TRACK_UNIT,
    TrackGeometry,
    wrap_angle,
)

__all__ = [
    "INDICATOR_SLOTS",
    "N_INDICATORS",
    "N_TILES_AHEAD",
    "N_TILE_FEATURES",
    "TILE_SLOTS",
    "TILE_SPACING",
    "TRACK_HALF_WIDTH",
    "ObservationBuilder",
    "ObservationSlot",
    "slot_table_markdown",
    "synthetic_observation",
]

#: Normalisation constants (value / scale, then clipped into [-1, 1]).
SPEED_SCALE = 100.0  # speed readout, world units per second
ANGULAR_VELOCITY_SCALE = 5.0  # rad/s
LATERAL_VELOCITY_SCALE = 20.0  # world units per second
#: rad: CarRacing's steering joint limit. The steer action is the wheels' target angle in radians,
#: so it saturates here: commands of 0.4 and above all give full lock.
WHEEL_ANGLE_LIMIT = 0.4
#: The `turn_ahead` indicator looks at the road heading this many tiles past the 8 observed ones.
TURN_AHEAD_TILES = 24
# Car geometry (gymnasium car_dynamics: SIZE = 0.02, WHEELPOS, WHEEL_W) in world units, for the
# synthetic off-road estimate.
_WHEEL_POSITIONS = np.array([(-1.1, 1.6), (1.1, 1.6), (-1.1, -1.64), (1.1, -1.64)])
_WHEEL_HALF_WIDTH = 0.28


@dataclass(frozen=True, slots=True)
class ObservationSlot:
    """One value of the observation: where it sits, what it means, how it is scaled."""

    index: int
    name: str
    symbol: str
    unit: str
    normalisation: str
    description: str


TILE_SLOTS: tuple[ObservationSlot, ...] = (
    ObservationSlot(
        0, "x", "x", "track units", "none (clipped to [-1, 1])",
        "Lateral position of the tile centre in the car's frame, positive when the tile centre "
        "lies to the car's right, i.e. the car is LEFT of it. For the nearest tile of a car "
        "aligned with the road this is the offset from the centre line; beyond 0.2 either way "
        "is grass.",
    ),
    ObservationSlot(
        1, "y", "y", "track units", "none (clipped to [-1, 1])",
        "Longitudinal position of the tile centre in the car's frame, positive ahead of the car. "
        f"Consecutive tiles are about {TILE_SPACING:.3f} apart.",
    ),
    ObservationSlot(
        2, "offset", "d", "track units", "none (clipped to [-1, 1])",
        "The car's true cross-track offset from this tile's centre line, measured along the "
        "tile's own lateral axis, positive = car left of the centre line; independent of the "
        "car's heading.",
    ),
    ObservationSlot(
        3, "curvature", "kappa", "rad per tile",
        f"/ {TRACK_TURN_RATE} (the generator's largest turn)",
        "Signed road curvature at this tile: heading change from the tile before to the tile "
        "after, halved; positive = the road turns left.",
    ),
    ObservationSlot(
        4, "theta", "theta", "rad", "/ pi",
        "Heading of the tile relative to the car's heading, positive = the road (seen from the "
        "car) points to the left.",
    ),
    ObservationSlot(
        5, "distance", "dist", "track units", "none (clipped to [0, 1])",
        "Straight-line distance from the car to the tile centre.",
    ),
    ObservationSlot(
        6, "border", "border", "flag", "0 or 1",
        "1 if the tile carries CarRacing's red-white kerb, i.e. it belongs to a sharp corner "
        "(four consecutive heading steps the same way, each above 0.2 x 0.31 rad).",
    ),
)

INDICATOR_SLOTS: tuple[ObservationSlot, ...] = (
    ObservationSlot(
        0, "speed", "v", "world units / s (the speed readout)",
        f"/ {SPEED_SCALE:g}, clipped to [0, 1]",
        "Speed of the car's body.",
    ),
    ObservationSlot(
        1, "heading", "psi", "rad", "/ pi",
        "Absolute heading of the car in the world (Box2D angle wrapped to [-pi, pi): 0 = facing "
        "world +y, positive = turned counter-clockwise).",
    ),
    ObservationSlot(
        2, "angular_velocity", "omega", "rad / s", f"/ {ANGULAR_VELOCITY_SCALE:g}",
        "Yaw rate of the car's body, positive = turning left.",
    ),
    ObservationSlot(
        3, "lateral_velocity", "v_lat", "world units / s", f"/ {LATERAL_VELOCITY_SCALE:g}",
        "Sideways velocity in the car's frame, positive = sliding to the left (skidding).",
    ),
    ObservationSlot(
        4, "steering", "delta", "rad", f"/ {WHEEL_ANGLE_LIMIT} (the wheel's joint limit)",
        "Front-wheel angle, in the action's convention: positive = wheels turned right; 1 is full "
        "lock, which a steer command of 0.4 or more reaches. Lags the steer command because "
        "CarRacing turns the wheels with a speed-limited motor (3 rad/s).",
    ),
    ObservationSlot(
        5, "off_road", "grass", "fraction of wheels", "0 to 1",
        "Share of the four wheels touching no road tile (on grass, where grip drops to 60%).",
    ),
    ObservationSlot(
        6, "turn_ahead", "turn", "rad", "/ pi",
        f"Road heading change from the last observed tile to {TURN_AHEAD_TILES} tiles beyond it "
        "(the bend after the 8 observed tiles), positive = left.",
    ),
)

_TILE_SLOT = {slot.name: slot.index for slot in TILE_SLOTS}
_IND_SLOT = {slot.name: slot.index for slot in INDICATOR_SLOTS}


class ObservationBuilder:
    """Builds observations on one track, keeping the nearest tile between calls.

    The geometry arrays are padded at both ends with wrapped copies, so the tiles ahead of any
    index are one contiguous slice (a view, not a gather).
    """

    #: Tiles searched behind and ahead of the previous nearest tile.
    WINDOW_BACK = 3
    WINDOW_AHEAD = 6

    def __init__(self, geometry: TrackGeometry) -> None:
        self.geometry = geometry
        self.n_tiles = geometry.n_tiles
        self._pad = self.WINDOW_BACK
        ahead = N_TILES_AHEAD + TURN_AHEAD_TILES + self.WINDOW_AHEAD + 1
        self._centres = self._padded(geometry.centres, ahead)
        self._normals = self._padded(geometry.normals, ahead)
        self._headings = self._padded(np.unwrap(geometry.headings), ahead, unwrap=True)
        self._kappa = self._padded(geometry.curvature / TRACK_TURN_RATE, ahead)
        self._border = self._padded(geometry.border.astype(np.float64), ahead)
        self._tiles = np.zeros((N_TILES_AHEAD, N_TILE_FEATURES))
        self.tile = 0

    def _padded(self, values: np.ndarray, ahead: int, *, unwrap: bool = False) -> np.ndarray:
        n = self.n_tiles
        index = np.arange(-self._pad, n + ahead)
        out = values[index % n]
        if unwrap:
            # keep headings continuous across the lap seam so differences need no wrapping
            turn = values[-1] - values[0] + wrap_angle(values[0] - values[-1])
            out = out + np.floor_divide(index, n) * turn
        return np.ascontiguousarray(out)

    def locate(self, position: np.ndarray) -> int:
        """Update and return the nearest tile, searching a window around the last one."""
        start = self.tile  # padded index of (tile - WINDOW_BACK) is `tile`
        window = self._centres[start : start + self.WINDOW_BACK + self.WINDOW_AHEAD + 1]
        offset = window - position
        dist2 = offset[:, 0] * offset[:, 0] + offset[:, 1] * offset[:, 1]
        best = int(dist2.argmin())
        edge = best == 0 or best == len(dist2) - 1
        far = dist2[best] > (4 * TRACK_HALF_WIDTH * WORLD_PER_TRACK_UNIT) ** 2
        if edge or far:
            self.tile = self.geometry.nearest_tile(position)
        else:
            self.tile = (self.tile + best - self.WINDOW_BACK) % self.n_tiles
        return self.tile

    def reset(self, tile: int) -> None:
        self.tile = tile % self.n_tiles

    def tiles(self, position: np.ndarray, angle: float) -> np.ndarray:
        """``tiles`` (8, 7) for a car at world `position` with Box2D `angle`, unclipped copy."""
        k = self.tile + self._pad
        centres = self._centres[k : k + N_TILES_AHEAD]
        heading = angle + math.pi / 2
        cos_h, sin_h = math.cos(heading), math.sin(heading)
        rel = (centres - position) * (1.0 / WORLD_PER_TRACK_UNIT)
        out = self._tiles
        out[:, 0] = rel[:, 0] * sin_h - rel[:, 1] * cos_h
        out[:, 1] = rel[:, 0] * cos_h + rel[:, 1] * sin_h
        normals = self._normals[k : k + N_TILES_AHEAD]
        out[:, 2] = -(rel[:, 0] * normals[:, 0] + rel[:, 1] * normals[:, 1])
        out[:, 3] = self._kappa[k : k + N_TILES_AHEAD]
        relative = self._headings[k : k + N_TILES_AHEAD] - heading
        out[:, 4] = ((relative + math.pi) % (2 * math.pi) - math.pi) * (1.0 / math.pi)
        out[:, 5] = np.hypot(rel[:, 0], rel[:, 1])
        out[:, 6] = self._border[k : k + N_TILES_AHEAD]
        result = out.astype(np.float32)
        return _clip_unit(result)

    def turn_ahead(self) -> float:
        """Road heading change over the TURN_AHEAD_TILES tiles after the observed ones (rad)."""
        k = self.tile + self._pad + N_TILES_AHEAD - 1
        return float(self._headings[k + TURN_AHEAD_TILES] - self._headings[k])

    def offset_from_centre(self, position: np.ndarray) -> float:
        """The car's signed cross-track offset from the nearest tile's centre line (track units)."""
        k = self.tile + self._pad
        rel = position - self._centres[k]
        normal = self._normals[k]
        return float(rel[0] * normal[0] + rel[1] * normal[1]) / WORLD_PER_TRACK_UNIT


def indicators_from_state(
    speed: float,
    angle: float,
    angular_velocity: float,
    lateral_velocity: float,
    wheel_angle: float,
    off_road: float,
    turn_ahead: float,
) -> np.ndarray:
    """``indicators`` (7,) from the car's state in physical units (see INDICATOR_SLOTS)."""
    values = np.array(
        [
            speed / SPEED_SCALE,
            ((angle + math.pi) % (2 * math.pi) - math.pi) / math.pi,
            angular_velocity / ANGULAR_VELOCITY_SCALE,
            lateral_velocity / LATERAL_VELOCITY_SCALE,
            -wheel_angle / WHEEL_ANGLE_LIMIT,
            off_road,
            turn_ahead / math.pi,
        ],
        dtype=np.float32,
    )
    return _clip_unit(values)


def _clip_unit(values: np.ndarray) -> np.ndarray:
    """Clip into [-1, 1] in place (the ufuncs directly: np.clip's wrapper costs microseconds)."""
    np.maximum(values, -1.0, out=values)
    np.minimum(values, 1.0, out=values)
    return values


def synthetic_observation(
    offset: float = 0.0,
    heading: float = 0.0,
    speed: float = 0.0,
    curvature: float = 0.0,
    border: float | Sequence[float] | None = None,
    *,
    along: float = 0.0,
    absolute_heading: float = 0.0,
    angular_velocity: float | None = None,
    lateral_velocity: float = 0.0,
    steering: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """A plausible observation on a straight (curvature 0) or evenly curved road.

    Args:
        offset: the car's offset from the centre line, track units, positive = left (as `x`).
        heading: the car's heading relative to the road, radians, positive = car turned left.
        speed: speed on the readout's scale (world units per second, e.g. 40).
        curvature: heading change per tile, radians, positive = road turns left (the `curvature`
            slot before its / 0.31 normalisation). CarRacing's roads stay within +-0.31.
        border: the border flag of the 8 tiles (one value or 8); None applies CarRacing's rule
            to the constant curvature.
        along: the car's position along the road from the nearest tile's centre, track units,
            positive = ahead of it (within +-TILE_SPACING / 2 on a real track).
        absolute_heading: the car's world heading (radians, Box2D convention).
        angular_velocity: yaw rate (rad/s, positive = left); None means following the road.
        lateral_velocity: sideways velocity (world units/s, positive = left).
        steering: wheel angle in the action's convention, as a fraction of the joint limit
            (the `steering` indicator; a steer action of 0.4 rad or more is 1).

    Returns:
        ``(tiles (8, 7), indicators (7,))`` float32, clipped into [-1, 1] like real observations.
    """
    steps = np.arange(N_TILES_AHEAD + 1)
    tile_headings = curvature * steps  # road heading at each tile, tile 0 along +x
    # consecutive centres are midpoints of equal track segments: step along their mean direction
    chord = 0.5 * (np.exp(1j * tile_headings[:-1]) + np.exp(1j * tile_headings[1:]))
    centres = np.concatenate([[0j], np.cumsum(chord)]) * TILE_SPACING
    car = along + 1j * offset  # tile 0's frame, track units
    car_heading = heading
    rel = (centres[:N_TILES_AHEAD] - car) * np.exp(-1j * car_heading)
    tiles = np.zeros((N_TILES_AHEAD, N_TILE_FEATURES))
    tiles[:, 0] = -rel.imag
    tiles[:, 1] = rel.real
    normals = 1j * np.exp(1j * tile_headings[:N_TILES_AHEAD])
    tiles[:, 2] = -((centres[:N_TILES_AHEAD] - car) * np.conj(normals)).real
    tiles[:, 3] = curvature / TRACK_TURN_RATE
    tiles[:, 4] = wrap_angle(tile_headings[:N_TILES_AHEAD] - car_heading) / math.pi
    tiles[:, 5] = np.abs(rel)
    if border is None:
        border = 1.0 if abs(curvature) > 0.2 * TRACK_TURN_RATE else 0.0
    tiles[:, 6] = np.broadcast_to(np.asarray(border, dtype=np.float64), (N_TILES_AHEAD,))
    if angular_velocity is None:
        angular_velocity = speed * curvature / TRACK_DETAIL_STEP_WORLD
    indicators = indicators_from_state(
        speed=speed,
        angle=absolute_heading,
        angular_velocity=angular_velocity,
        lateral_velocity=lateral_velocity,
        wheel_angle=-steering * WHEEL_ANGLE_LIMIT,
        off_road=_synthetic_off_road(offset, heading, curvature),
        turn_ahead=curvature * TURN_AHEAD_TILES,
    )
    out = tiles.astype(np.float32)
    np.clip(out, -1.0, 1.0, out=out)
    return out, indicators


def _synthetic_off_road(offset: float, heading: float, curvature: float) -> float:
    """Share of wheels beyond the road edge, measured from the nearest tile's centre line."""
    cos_h, sin_h = math.cos(heading), math.sin(heading)
    # wheel (right, forward) offsets in the car frame -> lateral (left) offset in the road frame
    lateral = (
        offset * WORLD_PER_TRACK_UNIT
        + _WHEEL_POSITIONS[:, 1] * sin_h
        - _WHEEL_POSITIONS[:, 0] * cos_h
    )
    # on a bend the road centre line bends toward the wheels ahead of the tile centre
    ahead = _WHEEL_POSITIONS[:, 1] * cos_h
    lateral = lateral - 0.5 * curvature / TRACK_DETAIL_STEP_WORLD * ahead**2
    edge = TRACK_HALF_WIDTH * WORLD_PER_TRACK_UNIT + _WHEEL_HALF_WIDTH
    return float(np.mean(np.abs(lateral) > edge))


def slot_table_markdown() -> str:
    """The observation table of docs/environment.md, rendered from the slot data."""
    lines = []
    for title, slots in (("tiles[:, i]", TILE_SLOTS), ("indicators[i]", INDICATOR_SLOTS)):
        lines.append(f"| {title} | name | symbol | unit | normalisation | meaning |")
        lines.append("|---|---|---|---|---|---|")
        for slot in slots:
            lines.append(
                f"| {slot.index} | `{slot.name}` | {slot.symbol} | {slot.unit} | "
                f"{slot.normalisation} | {slot.description} |"
            )
        lines.append("")
    return "\n".join(lines).rstrip() + "\n"


TABLE_BEGIN = "<!-- observation-table:begin -->\n"
TABLE_END = "<!-- observation-table:end -->"
DOCS_PAGE = Path(__file__).resolve().parents[3] / "docs" / "environment.md"


def update_docs_page(path: Path = DOCS_PAGE) -> None:
    """Rewrite the table between the markers of docs/environment.md from the slot data."""
    page = path.read_text()
    head, rest = page.split(TABLE_BEGIN, 1)
    _, tail = rest.split(TABLE_END, 1)
    path.write_text(head + TABLE_BEGIN + slot_table_markdown() + TABLE_END + tail)
