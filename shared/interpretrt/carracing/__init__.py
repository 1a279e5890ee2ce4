"""The structured CarRacing environment and what surrounds it.

Importing this package registers ``interpret/StructuredCarRacing-v0`` with Gymnasium, so both of
these work::

    import gymnasium
    import interpretrt.carracing
    env = gymnasium.make("interpret/StructuredCarRacing-v0")

    # from a bare interpreter, with Gymnasium's "module:id" syntax
    env = gymnasium.make("interpretrt.carracing:interpret/StructuredCarRacing-v0")

The package itself stays light: it imports neither gymnasium nor Box2D, because
`interpretrt.demonstration` imports `interpretrt.carracing.start` and the store reads
demonstrations without a physics engine. Registration therefore happens at once if gymnasium is
already imported, and otherwise the moment gymnasium is first imported (a one-shot import hook).
The public names below are loaded on first use.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
from types import ModuleType
from typing import Any

ENV_ID = "interpret/StructuredCarRacing-v0"
ENTRY_POINT = "interpretrt.carracing.env:StructuredCarRacing"

# public name -> the submodule that defines it
_EXPORTS = {
    "StructuredCarRacing": "env",
    "TILE_SLOTS": "observation",
    "INDICATOR_SLOTS": "observation",
    "ObservationSlot": "observation",
    "TILE_SPACING": "observation",
    "TRACK_HALF_WIDTH": "observation",
    "N_TILES_AHEAD": "spaces",
    "synthetic_observation": "observation",
    "StartConfig": "start",
    "NOMINAL_START": "start",
    "TrackGeometry": "track",
    "effective_average_speed": "metric",
    "ProgressTracker": "metric",
    "ActionNoise": "noise",
    "NOISE_LEVELS": "noise",
    "Teacher": "teachers",
    "TEACHERS": "teachers",
    "expert_policy": "teachers",
    "drive_demonstration": "teachers",
}

__all__ = ["ENV_ID", "ENTRY_POINT", "register_envs", *_EXPORTS]


def register_envs() -> None:
    """Register the environment ids with Gymnasium (idempotent)."""
    import gymnasium

    from interpretrt.carracing.metric import CUTOFF_STEPS

    if ENV_ID not in gymnasium.registry:
        gymnasium.register(
            id=ENV_ID,
            entry_point=ENTRY_POINT,
            # The env truncates itself there too (with its metrics); the spec says so to the
            # tools that read it.
            max_episode_steps=CUTOFF_STEPS,
        )


class _RegisterWhenGymnasiumLoads(importlib.abc.MetaPathFinder):
    """Finds nothing itself; wraps gymnasium's loader so registration runs after it loads."""

    def find_spec(self, fullname: str, path: Any, target: Any = None) -> Any:
        if fullname != "gymnasium":
            return None
        sys.meta_path.remove(self)
        spec = importlib.machinery.PathFinder.find_spec(fullname, path)
        if spec is None or spec.loader is None:
            return spec
        loader = spec.loader
        original_exec = loader.exec_module

        def exec_module(module: ModuleType) -> None:
            original_exec(module)
            register_envs()

        loader.exec_module = exec_module  # type: ignore[method-assign]  # the hook wraps the loader's
        return spec


if "gymnasium" in sys.modules:
    register_envs()
elif not any(isinstance(f, _RegisterWhenGymnasiumLoads) for f in sys.meta_path):
    sys.meta_path.insert(0, _RegisterWhenGymnasiumLoads())


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{module}"), name)


def __dir__() -> list[str]:
    return sorted(__all__)
