"""A made-up study with effects we planted, in the tidy format the study export writes.

`simulate_tidy_study(seed, n_per_condition, effects)` draws participants, their evaluation runs
and their trials with numpy (seeded, so the same seed gives the same study). The analysis should
find what was planted: a lab can run its pipeline on it before it has real data, and the tests
check each analysis against it.

Levels (the baseline's; InterPReT adds the planted effect): nominal average speed 50 (SD 10
between participants); evaluation runs 38 on unseen tracks, 42 from edge-case starts, 25 under
action noise, with participant SD 6, track SD 5 and run SD 14, clipped to [0, 100]; 8000
demonstration steps (log-normal); SUS sum 28 (SD 3, whole points in [0, 40]); perception 4.3
seen and 3.9 unseen (1–7); 30 minutes. Each participant trains 4–11 policies; their nominal
average speed climbs by the planted slope per trial and the last one is the submitted policy.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np
import pandas as pd

from interpretrt.analysis.study_data import RUN_COLUMNS, TRIAL_COLUMNS, StudyData

SEEN_TRACK = 0
FIRST_UNSEEN_TRACK = 101
NOMINAL_MEAN, NOMINAL_SD = 50.0, 10.0
LEVEL_MEANS = {"unseen": 38.0, "edge": 42.0, "noisy": 25.0}
PARTICIPANT_SD, TRACK_SD, RUN_SD = 6.0, 5.0, 14.0
TRIAL_NOISE_SD = 4.0


@dataclass(frozen=True)
class PlantedEffects:
    """InterPReT − baseline, per measure (0 = no effect), and the slope over trials."""

    nominal: float = 0.0
    unseen: float = 0.0
    edge: float = 0.0
    noisy: float = 0.0
    demo_steps_ratio: float = 1.0  # InterPReT's steps = baseline's × this
    perception_seen: float = 0.0
    perception_unseen: float = 0.0
    sus: float = 0.0
    completion_minutes: float = 0.0
    trial_slope_interpret: float = 0.0
    trial_slope_baseline: float = 0.0

    @classmethod
    def of(cls, effects: PlantedEffects | Mapping[str, float] | None) -> PlantedEffects:
        if effects is None:
            return cls()
        if isinstance(effects, PlantedEffects):
            return effects
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(effects) - known)
        if unknown:
            raise ValueError(f"unknown planted effect(s) {unknown}; known: {sorted(known)}")
        return cls(**{k: float(v) for k, v in effects.items()})


def simulate_tidy_study(seed: int, n_per_condition: int = 17,
                        effects: PlantedEffects | Mapping[str, float] | None = None, *,
                        n_withdrawn: int = 0, n_incomplete: int = 0,
                        plant_outlier: bool = False, outlier_z: float = 3.5,
                        n_unseen_tracks: int = 10, starts_per_track: int = 47,
                        edge_starts: int = 46, trials: tuple[int, int] = (4, 11)) -> StudyData:
    """A complete study with `n_per_condition` complete participants in each condition.

    n_withdrawn / n_incomplete add that many more participants (conditions alternating) who
    did not finish. plant_outlier adds one more complete baseline participant whose nominal
    average speed lies `outlier_z` pooled SDs below the pooled mean (it needs enough others:
    about 17 per condition for 3.5 SD inside [0, 100]).
    """
    if n_per_condition < 1:
        raise ValueError("n_per_condition must be at least 1")
    planted = PlantedEffects.of(effects)
    rng = np.random.default_rng(seed)
    conditions = ["interpret", "baseline"] * n_per_condition
    track_effect = {SEEN_TRACK: rng.normal(0.0, TRACK_SD)}
    unseen = [FIRST_UNSEEN_TRACK + i for i in range(n_unseen_tracks)]
    track_effect.update({t: rng.normal(0.0, TRACK_SD) for t in unseen})

    people: list[dict[str, object]] = []
    runs: list[pd.DataFrame] = []
    trial_rows: list[pd.DataFrame] = []
    nominals: list[float] = []
    for index, condition in enumerate(conditions):
        pid = index + 1
        skill = rng.normal()
        algo = condition == "interpret"
        nominal = NOMINAL_MEAN + (planted.nominal if algo else 0.0) + NOMINAL_SD * skill
        nominal = float(np.clip(nominal, 0.0, 100.0))
        nominals.append(round(nominal, 3))
        people.append(_participant(rng, pid, condition, "complete", nominal, planted))
        runs.append(_runs(rng, pid, condition, nominal, PARTICIPANT_SD * skill, planted,
                          track_effect, unseen, starts_per_track, edge_starts))
        slope = planted.trial_slope_interpret if algo else planted.trial_slope_baseline
        trial_rows.append(_trials(rng, pid, condition, nominal, slope, trials))
    if plant_outlier:
        pid = len(people) + 1
        value = _outlier_value(nominals, outlier_z)
        people.append(_participant(rng, pid, "baseline", "complete", value, planted))
        runs.append(_runs(rng, pid, "baseline", value, value - NOMINAL_MEAN, planted,
                          track_effect, unseen, starts_per_track, edge_starts))
        trial_rows.append(_trials(rng, pid, "baseline", value, 0.0, trials))
    for k, status in enumerate(["withdrawn"] * n_withdrawn + ["incomplete"] * n_incomplete):
        pid = len(people) + 1
        condition = "interpret" if k % 2 == 0 else "baseline"
        people.append({"participant_id": pid, "condition": condition, "status": status})
        if status == "incomplete":
            nominal = NOMINAL_MEAN + NOMINAL_SD * rng.normal()
            trial_rows.append(_trials(rng, pid, condition, nominal, 0.0, (1, 3)))
    participants = pd.DataFrame(people).reindex(columns=[
        "participant_id", "condition", "status", "nominal_eas", "demo_steps", "sus_sum",
        "perception_seen", "perception_unseen", "completion_minutes", "bonus"])
    run_frame = pd.concat(runs, ignore_index=True) if runs else pd.DataFrame(
        columns=[c.name for c in RUN_COLUMNS])
    trial_frame = pd.concat(trial_rows, ignore_index=True) if trial_rows else pd.DataFrame(
        columns=[c.name for c in TRIAL_COLUMNS])
    return StudyData.from_frames(participants, run_frame, trial_frame)


def _participant(rng: np.random.Generator, pid: int, condition: str, status: str,
                 nominal: float, planted: PlantedEffects) -> dict[str, object]:
    algo = condition == "interpret"
    steps = float(np.exp(rng.normal(np.log(8000.0), 0.5)))
    if algo:
        steps *= planted.demo_steps_ratio
    return {
        "participant_id": pid, "condition": condition, "status": status,
        "nominal_eas": round(nominal, 3),
        "demo_steps": int(round(steps)),
        "sus_sum": float(np.clip(np.round(rng.normal(28.0 + (planted.sus if algo else 0.0),
                                                     3.0)), 0, 40)),
        "perception_seen": _likert(rng, 4.3 + (planted.perception_seen if algo else 0.0), 1.6),
        "perception_unseen": _likert(rng, 3.9 + (planted.perception_unseen if algo else 0.0),
                                     1.9),
        "completion_minutes": round(float(max(10.0, rng.normal(
            30.0 + (planted.completion_minutes if algo else 0.0), 12.0))), 2),
        "bonus": round(5.0 * float(np.clip(nominal / 70.0, 0.0, 1.0)), 2),
    }


def _likert(rng: np.random.Generator, mean: float, sd: float) -> int:
    return int(np.clip(np.round(rng.normal(mean, sd)), 1, 7))


def _runs(rng: np.random.Generator, pid: int, condition: str, nominal: float, intercept: float,
          planted: PlantedEffects, track_effect: Mapping[int, float], unseen: list[int],
          starts_per_track: int, edge_starts: int) -> pd.DataFrame:
    algo = condition == "interpret"
    suites, tracks, indices = ["nominal"], [SEEN_TRACK], [0]
    for track in unseen:
        suites += ["unseen"] * starts_per_track
        tracks += [track] * starts_per_track
        indices += list(range(starts_per_track))
    suites += ["edge"] * edge_starts
    tracks += [SEEN_TRACK] * edge_starts
    indices += list(range(edge_starts))
    suites += ["noise_low", "noise_high"]
    tracks += [SEEN_TRACK, SEEN_TRACK]
    indices += [0, 0]
    level = {"unseen": "unseen", "edge": "edge", "noise_low": "noisy", "noise_high": "noisy"}
    effect = {"unseen": planted.unseen, "edge": planted.edge, "noisy": planted.noisy}
    means = [np.nan] + [LEVEL_MEANS[level[s]] + (effect[level[s]] if algo else 0.0)
                        + intercept + track_effect[t]
                        for s, t in zip(suites[1:], tracks[1:], strict=True)]
    eas = np.clip(np.asarray(means) + rng.normal(0.0, RUN_SD, len(means)), 0.0, 100.0)
    eas[0] = nominal
    return pd.DataFrame({"participant_id": pid, "condition": condition, "suite_condition": suites,
                         "track_seed": tracks, "run_index": indices, "eas": np.round(eas, 3)})


def _trials(rng: np.random.Generator, pid: int, condition: str, final: float, slope: float,
            span: tuple[int, int]) -> pd.DataFrame:
    n = int(rng.integers(span[0], span[1] + 1))
    index = np.arange(1, n + 1)
    values = final - slope * (n - index) + rng.normal(0.0, TRIAL_NOISE_SD, n)
    values[-1] = final
    return pd.DataFrame({"participant_id": pid, "condition": condition, "trial_index": index,
                         "nominal_eas": np.round(np.clip(values, 0.0, 100.0), 3)})


def _outlier_value(others: list[float], z: float) -> float:
    """The value that lies `z` pooled SDs (ddof 1, itself included) below the pooled mean."""
    values = np.asarray(others, dtype="float64")
    m = values.size
    n = m + 1
    spread = float(np.sum((values - values.mean()) ** 2))
    room = m**3 / n**2 - z**2 * m / n
    if room <= 0:
        raise ValueError(f"with {m} other participants no value lies {z:g} SD from the pooled "
                         "mean; plant the outlier in a larger study")
    value = float(values.mean() - np.sqrt(z**2 * spread / room))
    if value < 0:
        raise ValueError(f"an outlier {z:g} SD below the mean would need an average speed of "
                         f"{value:.1f}; plant it in a larger study")
    return value
