"""Driving a policy artefact in a sandbox child, and the schemas of what comes back.

Every drive of a trained artefact (a test drive, a replay, an evaluation chunk) runs in a sandbox
child, since a structure's code runs there. The child sends back numbers only: the pose, speed,
actions and readouts per step and the episode's metrics (`DrivenEpisode`), or one `EpisodeMetrics`
per run of a chunk. The parent checks them against these schemas and builds its own records; the
artefact itself is checked in the parent before it is sent (`check_artifact`), so a malformed file
or refused code gets its real message.

The child bodies (`drive_artifact`, `drive_runs`) import only what the fork server preloaded.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, model_validator

from interpretrt.policy import wire
from interpretrt.policy.errors import SandboxProtocolError, reportable
from interpretrt.policy.sandbox import SandboxLimits, report_progress, run_sandboxed

READOUT_NAMES = ("speed", "average_speed", "distance_to_centre", "angle")
_STRICT = ConfigDict(extra="forbid", strict=True, arbitrary_types_allowed=True)
_STEPS = wire.array("float32", (None,))
_ACTIONS = wire.array("float32", (None, 3))
#: A streamed state: the step, then the numbers of `interpretrt.carracing.rollout.STREAMED_STATE`.
STREAMED_VALUES = 8


class EpisodeMetrics(BaseModel):
    """One episode's figures (`interpretrt.carracing.metric.episode_metrics`)."""

    model_config = ConfigDict(extra="forbid", strict=True)

    eas: float
    progress: float
    tiles_covered: int
    n_tiles: int
    time_s: float
    off_track_s: float
    completed: bool
    steps: int
    ended_early: bool

    @model_validator(mode="after")
    def _in_range(self) -> EpisodeMetrics:
        if not (0 <= self.eas < 1e4 and 0 <= self.steps <= 10**6 and 0 <= self.tiles_covered
                <= self.n_tiles <= 10**5 and 0 <= self.time_s < 1e6 and 0 <= self.off_track_s
                < 1e6 and -1e6 < self.progress < 1e6):
            raise ValueError("episode figures out of range")
        return self


class DrivenEpisode(BaseModel):
    """One drive: per-step arrays (all of the same length) and its metrics."""

    model_config = _STRICT

    x: _STEPS  # type: ignore[valid-type]  # wire.array: a type made at run time
    y: _STEPS  # type: ignore[valid-type]  # as above
    angle: _STEPS  # type: ignore[valid-type]  # as above
    speed: _STEPS  # type: ignore[valid-type]  # as above
    actions: _ACTIONS  # type: ignore[valid-type]  # as above
    readouts: dict[str, _STEPS]  # type: ignore[valid-type]  # as above
    metrics: EpisodeMetrics

    @model_validator(mode="after")
    def _consistent(self) -> DrivenEpisode:
        steps = len(self.actions)
        columns = [self.x, self.y, self.angle, self.speed, *self.readouts.values()]
        if any(len(column) != steps for column in columns) or steps != self.metrics.steps:
            raise ValueError("the per-step arrays differ in length")
        if set(self.readouts) - set(READOUT_NAMES):
            raise ValueError("unknown readouts")
        if not all(np.isfinite(column).all() for column in (*columns, self.actions)):
            raise ValueError("non-finite values in a drive")
        return self

    def trajectory(self, track_seed: int, start: Any, noise: str | None) -> Any:
        """A `Trajectory` record (without observations: the child does not send them)."""
        from interpretrt.carracing.rollout import Trajectory

        steps = len(self.actions)
        return Trajectory(
            track_seed=track_seed, start=start, noise=noise, x=self.x, y=self.y,
            angle=self.angle, speed=self.speed, actions=self.actions,
            readouts=dict(self.readouts), tiles=np.zeros((steps, 8, 7), np.float32),
            indicators=np.zeros((steps, 7), np.float32), metrics=self.metrics.model_dump(),
        )


def check_artifact(artifact: bytes) -> None:
    """Parse the artefact and validate its code here, before any child sees it."""
    from interpretrt.policy.artifact import load_artifact
    from interpretrt.policy.validation import FEATURES_CLASS, POLICY_CLASS, validate_code

    loaded = load_artifact(artifact)
    if loaded.kind != "mlp":
        default = POLICY_CLASS if loaded.kind == "structured" else FEATURES_CLASS
        validate_code(loaded.code, loaded.class_name or default)


def drive_in_sandbox(artifact: bytes, track_seed: int, start: Any, noise: str | None = None,
                     noise_seed: int = 0, max_steps: int = 1000,
                     limits: SandboxLimits | None = None,
                     on_step: Callable[[list[float]], None] | None = None) -> Any:
    """Drive the artefact once from `start` (a StartConfig); returns a checked `Trajectory`.

    `on_step(values)`, when given, hears each state as the child drives it (`STREAMED_VALUES`
    finite numbers, the step first); it may raise to stop the drive (the child is killed). The
    trajectory is the same with or without it.
    """
    check_artifact(artifact)
    progress = None if on_step is None else _checked_steps(on_step)
    episode = run_sandboxed(drive_artifact, artifact, track_seed, start.to_dict(), noise,
                            noise_seed, max_steps, on_step is not None, result=DrivenEpisode,
                            limits=limits, progress=progress)
    return episode.trajectory(track_seed, start, noise)


def _checked_steps(on_step: Callable[[list[float]], None]) -> Callable[[Any], None]:
    """The child's step reports are hostile numbers: only well-formed ones reach `on_step`."""
    def forward(payload: Any) -> None:
        if not (isinstance(payload, list) and len(payload) == STREAMED_VALUES
                and all(math.isfinite(value) for value in payload)
                and float(payload[0]).is_integer() and 0 <= payload[0] <= 10**6):
            raise SandboxProtocolError("The sandboxed drive sent a malformed step report and "
                                       "was stopped.")
        on_step([float(value) for value in payload])
    return forward


# --- the child side ------------------------------------------------------------------------


def drive_artifact(artifact: bytes, track_seed: int, start: dict[str, Any], noise: str | None,
                   noise_seed: int, max_steps: int, stream: bool = False) -> dict[str, Any]:
    """Sandbox body: load the artefact here, in the child, drive once, send the numbers
    (with `stream`, each state as a progress message while driving)."""
    from interpretrt.carracing.rollout import PolicyOutputError, ReportingSlot, rollout
    from interpretrt.carracing.start import StartConfig
    from interpretrt.policy.loading import load_batch_policy

    slot = ReportingSlot(report_progress) if stream else None
    try:
        trajectory = rollout(load_batch_policy(artifact), track_seed,
                             StartConfig.from_dict(start), noise, max_steps,
                             noise_seed=noise_seed, slot=slot)
    except PolicyOutputError:
        raise reportable("drive.bad_action") from None
    finally:
        if slot is not None:
            slot.close()
    steps = {name: np.asarray(getattr(trajectory, name), np.float32)
             for name in ("x", "y", "angle", "speed")}
    return {**steps, "actions": np.asarray(trajectory.actions, np.float32),
            "readouts": {name: np.asarray(values, np.float32)
                         for name, values in trajectory.readouts.items()},
            "metrics": _metrics(trajectory.metrics)}


def drive_runs(artifact: bytes, runs: list[Any], batch: int) -> list[dict[str, Any]]:
    """Sandbox body of an evaluation chunk: every run in lock step, one metrics dict each."""
    from interpretrt.carracing.rollout import PolicyOutputError
    from interpretrt.carracing.suite import run_lockstep
    from interpretrt.policy.loading import load_batch_policy

    try:
        results = run_lockstep(load_batch_policy(artifact), runs, batch=batch)
    except PolicyOutputError:
        raise reportable("drive.bad_action") from None
    return [_metrics(result.metrics()) for result in results]


def _metrics(metrics: dict[str, Any]) -> dict[str, Any]:
    """Plain Python numbers of the schema's types (numpy scalars become floats, ints, bools)."""
    types = {name: field.annotation for name, field in EpisodeMetrics.model_fields.items()}
    return {name: kind(metrics.get(name, 0)) for name, kind in types.items()}  # type: ignore[misc]  # each is annotated
