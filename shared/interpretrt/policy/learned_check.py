"""Check what training learned before a participant sees it: probes and short drives, learned
values against the restructured prior.

`check_structure` (policy/checks.py) probes a structure's *initial* values only; a model that
training broke passes it (#13: after one profile's demonstrations the look-ahead shrank below a
tile, the car steered at full lock, the traction term cut the gas and the car never moved from
4 of 20 edge starts, while the centred standing-still probe still gave gas). `check_learned`
therefore runs, on the trained artefact and on the prior's (`training.prior_artifact`):

* the probes of `checks.PROBE_STATES` (judged by the same rules), and
* short drives on the participant's track from `CHECK_STARTS`: the start line, standing still off
  the centre to either side, standing still turned away from the road, and fast near the edge.

A drive *stalls* (covers under `STALL_PROGRESS` of a 1000-per-lap progress), *spins* (ends up
driving backwards: progress below `-STALL_PROGRESS`) or *leaves the road* (more than
`OFF_ROAD_S` seconds off it). Each problem of the trained model that its prior did not have
becomes one `Flag`, a sentence a participant can read ("after this training the car no longer
starts from standing: the demonstrations rarely show starting from rest"), kept with the
policy (its artefact's `sections["learned_check"]`) and in the training job's result.

Every drive and probe runs in sandbox children (`suite.evaluate_artifact`); the parent judges the
numbers they send back.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any, TypedDict

import numpy as np

from interpretrt.policy import wire
from interpretrt.policy.sandbox import SandboxLimits, run_sandboxed


class _Start(TypedDict, total=False):
    """The `StartConfig` fields a check drive sets."""

    fraction: float
    lateral_offset: float
    heading_offset: float
    speed: float


#: The drives: (name, what it is in words, StartConfig fields). Standing starts are off-centre:
#: the centred one is the probe's, which a broken model can pass.
CHECK_STARTS: tuple[tuple[str, str, _Start], ...] = (
    ("start_line", "from the start line", {"speed": 40.0}),
    ("standing_left", "from standing still left of the centre line",
     {"fraction": 0.25, "lateral_offset": 0.12, "speed": 0.0}),
    ("standing_right", "from standing still right of the centre line",
     {"fraction": 0.5, "lateral_offset": -0.12, "speed": 0.0}),
    ("standing_turned", "from standing still, turned away from the road",
     {"fraction": 0.75, "heading_offset": 0.6, "speed": 0.0}),
    ("fast_edge", "fast near the edge of the road",
     {"fraction": 0.1, "lateral_offset": -0.15, "speed": 70.0}),
)
BROKEN = ("After this training the strategy no longer gives a usable action in some "
          "situations (its learned values make it divide by zero or overflow): the car cannot "
          "be driven with it; train again with other demonstrations or instructions.")
#: Steps of each drive (the simulator's decisions, 50 per second: 8 s).
CHECK_STEPS = 400
STALL_PROGRESS = 10.0
OFF_ROAD_S = 2.0
#: Below this share of standing demonstration steps, "the demonstrations rarely show it".
RARE_SHARE = 0.02
STANDING_SPEED = 0.03


@dataclass
class Drive:
    name: str
    what: str
    progress: float
    off_track_s: float
    eas: float
    problem: str | None  # "stalls", "spins", "leaves the road" or None


@dataclass
class Flag:
    kind: str  # "stalls" | "spins" | "leaves the road" | "probe"
    start: str
    message: str


@dataclass
class LearnedCheck:
    """What the check found: the flags (sentences), and each drive of both models."""

    flags: list[Flag] = field(default_factory=list)
    trained: list[Drive] = field(default_factory=list)
    prior: list[Drive] = field(default_factory=list)
    probe_warnings: list[str] = field(default_factory=list)
    track_seed: int = 0

    @property
    def ok(self) -> bool:
        return not self.flags

    def to_dict(self) -> dict[str, Any]:
        return {"ok": self.ok, "flags": [asdict(f) for f in self.flags],
                "messages": [f.message for f in self.flags], "track_seed": self.track_seed,
                "trained": [asdict(d) for d in self.trained],
                "prior": [asdict(d) for d in self.prior],
                "probe_warnings": list(self.probe_warnings)}


def _problem(progress: float, off_track_s: float) -> str | None:
    if progress < -STALL_PROGRESS:
        return "spins"
    if progress < STALL_PROGRESS:
        return "stalls"
    if off_track_s > OFF_ROAD_S:
        return "leaves the road"
    return None


def _drives(artifact: bytes, track_seed: int, processes: int) -> list[Drive]:
    from interpretrt.carracing.start import StartConfig
    from interpretrt.carracing.suite import evaluate_artifact
    from interpretrt.carracing.suite_conditions import RunSpec

    runs = [RunSpec("check", track_seed, StartConfig(**fields), max_steps=CHECK_STEPS,
                    index=i) for i, (_, _, fields) in enumerate(CHECK_STARTS)]
    results = evaluate_artifact(artifact, runs, processes=processes, chunks_per_process=1)
    return [Drive(name, what, float(r.progress), float(r.off_track_s), float(r.eas),
                  _problem(float(r.progress), float(r.off_track_s)))
            for (name, what, _), r in zip(CHECK_STARTS, results, strict=True)]


def _probe_child(artifact: bytes) -> np.ndarray:
    """Sandbox body: the artefact's actions on the probe states."""
    from interpretrt.carracing.observation import synthetic_observation
    from interpretrt.policy.checks import PROBE_STATES
    from interpretrt.policy.loading import load_batch_policy

    states = [synthetic_observation(**kwargs) for _, _, kwargs in PROBE_STATES]
    policy = load_batch_policy(artifact)
    tiles = np.stack([t for t, _ in states]).astype(np.float32)
    indicators = np.stack([i for _, i in states]).astype(np.float32)
    return np.ascontiguousarray(policy(tiles, indicators), dtype=np.float32)


def probe_warnings(artifact: bytes, limits: SandboxLimits | None = None) -> dict[str, str]:
    """Probe name -> warning (policy/checks.py's rules) for an artefact's values."""
    from interpretrt.policy.checks import PROBE_STATES, judge_probe_actions

    actions = run_sandboxed(_probe_child, artifact, limits=limits,
                            result=wire.array("float32", (len(PROBE_STATES), 3)))
    return {p["name"]: p["warning"] for p in judge_probe_actions(np.asarray(actions))
            if p["warning"]}


def standing_share(demos: Sequence[Any]) -> float:
    """Share of demonstration steps taken at (about) standstill."""
    speeds: np.ndarray | list[float] = (
        np.concatenate([np.asarray(d.indicators)[:, 0] for d in demos]) if demos else [])
    return float(np.mean(np.asarray(speeds) < STANDING_SPEED)) if len(speeds) else 0.0


def _why(kind: str, start: str, demos: Sequence[Any]) -> str:
    if kind == "stalls" and start.startswith("standing"):
        share = standing_share(demos)
        if share < RARE_SHARE:
            return "the demonstrations rarely show starting from rest"
        return (f"{share:.0%} of the demonstration steps are at a standstill, and the car "
                "learned to stay there")
    if kind == "leaves the road":
        return "the demonstrations spend time off the road or recover late, and it copied that"
    if kind == "spins":
        return "it learned to steer so hard that the car turns round"
    return "the demonstrations pulled its values away from what the instructions set"


def _sentence(drive: Drive, before: Drive, demos: Sequence[Any]) -> str:
    if drive.problem == "stalls":
        lead = ("after this training the car no longer starts from standing"
                if drive.name.startswith("standing") else
                f"after this training the car stops {drive.what}")
    elif drive.problem == "spins":
        lead = f"after this training the car spins round {drive.what}"
    else:
        lead = (f"after this training the car leaves the road {drive.what} "
                f"({drive.off_track_s:.1f} s off it in {CHECK_STEPS / 50:.0f} s; before "
                f"training {before.off_track_s:.1f} s)")
    return f"{lead[0].upper()}{lead[1:]}: {_why(drive.problem or '', drive.name, demos)}."


def compare(trained: list[Drive], prior: list[Drive], demos: Sequence[Any],
            trained_probes: dict[str, str] | None = None,
            prior_probes: dict[str, str] | None = None) -> list[Flag]:
    """The flags: problems of the trained model that the prior did not have."""
    flags = []
    for after, before in zip(trained, prior, strict=True):
        if after.problem is not None and after.problem != before.problem:
            flags.append(Flag(after.problem, after.name, _sentence(after, before, demos)))
    for name, warning in (trained_probes or {}).items():
        if name not in (prior_probes or {}):
            flags.append(Flag("probe", name, f"After this training: {warning}"))
    return flags


def check_learned(trained: bytes, prior: bytes, track_seed: int, demos: Sequence[Any] = (),
                  processes: int = 1) -> LearnedCheck:
    """Drive and probe both artefacts; flag what training broke (see the module's text)."""
    from interpretrt.policy.errors import StructureFailed

    before = _drives(prior, track_seed, processes)
    before_probes = probe_warnings(prior)
    try:
        after = _drives(trained, track_seed, processes)
        after_probes = probe_warnings(trained)
    except StructureFailed:  # the learned values make the code return NaN or worse
        return LearnedCheck(flags=[Flag("fails", "", BROKEN)], prior=before,
                            track_seed=track_seed)
    return LearnedCheck(flags=compare(after, before, demos, after_probes, before_probes),
                        trained=after, prior=before,
                        probe_warnings=list(after_probes.values()),
                        track_seed=track_seed)
