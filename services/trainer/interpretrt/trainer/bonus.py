"""The paper's bonus rule: the submitted agent drives from rest at positions of the training track
the participant never started from, and its average speed there decides the bonus.

Positions are lap fractions drawn from a generator seeded by the participant, so a retried
evaluation drives the same ones; any within `CLEARANCE` of a start the participant used (a
demonstration's or a test drive's, and the nominal start line) is skipped.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np

from interpretrt.carracing.start import StartConfig
from interpretrt.carracing.suite_conditions import RunSpec

#: How far (share of a lap) a bonus start stays from every start the participant saw.
CLEARANCE = 0.04
#: Salt of the positions' generator, so they are not the suite's.
_SALT = 0xB0A5


def seen_fractions(starts: Iterable[dict[str, Any]], n_tiles: int | None) -> list[float]:
    """The lap fractions of the starts the participant used (tile starts need the tile count;
    a start with neither tile nor fraction is the start line)."""
    seen = [0.0]
    for start in starts:
        if start.get("fraction") is not None:
            seen.append(float(start["fraction"]) % 1.0)
        elif start.get("tile") is not None and n_tiles:
            seen.append((int(start["tile"]) % n_tiles) / n_tiles)
    return seen


def _distance(a: float, b: float) -> float:
    gap = abs(a - b) % 1.0
    return min(gap, 1.0 - gap)


def bonus_runs(participant_id: int, track_seed: int, count: int,
               seen: list[float]) -> list[RunSpec]:
    """`count` runs from rest at unseen lap positions of the training track."""
    rng = np.random.default_rng([_SALT, participant_id])
    chosen: list[float] = []
    for _ in range(2000):
        if len(chosen) == count:
            break
        fraction = float(rng.uniform(0.0, 1.0))
        if all(_distance(fraction, other) >= CLEARANCE for other in [*seen, *chosen]):
            chosen.append(round(fraction, 4))
    return [RunSpec(condition="bonus", track_seed=track_seed,
                    start=StartConfig(fraction=fraction, speed=0.0), index=index)
            for index, fraction in enumerate(chosen)]
