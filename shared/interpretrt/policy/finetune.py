"""InterPReT+: past the demonstrations, a trained structure's numbers tuned in the simulator.

Behaviour cloning can at best copy the person's driving. This optional stage after it (the
paper's future work) keeps the structure exactly as the instructions made it and tunes only its
named scalar constants (the numbers the strategy page reads: corner speed, look-ahead, gains) for
average speed over short drives on the participant's own track from their demonstrations' starts,
with CMA-ES (the `cma` package). The robustness conditions of the evaluation (unseen tracks, edge
starts, noise) are never driven here, so a bench can hold them out.

**The box: what the structure keeps meaning.** Each tuned constant stays within a factor
`FACTOR` (1.5) of its trained value, on the value the structure computes with (a weight read as
``softplus(w)`` is tuned on softplus(w), a speed read squared on its magnitude). A factor keeps
its sign (a damping weight never starts pushing the other way, which the paper saw make the car
wobble) and its order of size (a corner speed of 35 may become 23 to 52, never 90: "slow down
before bends" still slows down). Held as they are:

* constants the structure itself freezes (``requires_grad=False``: the steering lock, a
  threshold): they are units or rules, not tastes;
* `HELD` names, numbers a person states as a rule (``v_cap``: "never faster than 60");
* a constant the training switched off (under `MIN_SIZE`): a factor of nothing is nothing, and
  switching back on what the demonstrations turned off is for the person to ask;
* non-scalar tensors (none in the concept library's structures).

CMA-ES searches in box coordinates z in [-1, 1] per constant (value = trained x FACTOR^z, so
z = 0 is the trained structure and the search is scale-free), starting at 0.

**The score** of a set of values: over the drives, the mean average speed (progress, 1000 a lap,
per second of the drive) minus `OFF_ROAD_PENALTY` per second off the road (a car that cuts bends
over the grass is not what anyone asked for). The drives are deterministic (no noise), so a
candidate's score is exact and the trained values are kept unless a candidate beats them by
`MIN_GAIN`.

**Where code runs.** Every drive of a candidate runs in a sandbox child (`run_sandboxed`), which
loads the artefact and drives each candidate of a generation in turn, all starts in lock step
(`suite.run_lockstep`); it sends back numbers only (progress and off-road seconds), checked here.
The parent runs CMA-ES and writes the new artefact from the artefact it holds, with the numbers it
chose, so a structure cannot decide what gets stored.

**The noise guard** (`FinetuneConfig.guard_drives`: 0 by default here, 8 in the trainer). The score
is noise-free, so the search finds cars that corner closer to the limit and lose speed under action
noise. With the guard, the best few candidates (`GUARD_CANDIDATES`) and the trained values are
driven again on the same track and starts with action noise (low, then high), from noise seeds of
the guard's own (`GUARD_SEED_BASE` + i: never the evaluation's, which count from 0); the fastest
candidate that is not worse than the trained values there is kept, and none if all are. It runs
after the search, outside `budget_s`; its seconds are in `guard_seconds`.

**Budget.** `FinetuneConfig.budget_s` (wall clock, default 40 s: what a participant waits on top
of training) and `max_evaluations`; the search stops at whichever comes first and keeps the best
so far. docs/benchmarks.md ("Fine-tuning past the demonstrations") has the timings.

`finetune(artifact, track_seed, starts)` returns a `FinetuneResult`: the artefact (the trained
one unchanged, or the tuned one with `sections["finetune"]`), the scores, and per constant what
changed, in the strategy page's words ("it learned to take bends faster: corner speed 35 -> 48").
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from interpretrt.policy.errors import SandboxProtocolError, TrainingError
from interpretrt.policy.sandbox import SandboxLimits, run_sandboxed

#: Each constant stays within this factor of its trained value (see the module's text).
FACTOR = 1.5
#: Below this size a constant counts as switched off and is held.
MIN_SIZE = 0.02
#: Constants a person states as a rule; never tuned.
HELD = frozenset({"v_cap", "steer_lock"})
#: Speed units lost per second off the road in the score.
OFF_ROAD_PENALTY = 5.0
#: A candidate must beat the trained values by this much (speed units) to replace them.
MIN_GAIN = 0.5
#: A constant whose value changed by less than this share is not reported as changed.
REPORT_SHARE = 0.05
#: The sentences name at most this many changes (the largest); the rest are counted.
NAMED_CHANGES = 4
#: The noise guard's seeds start here: far from the evaluation suite's (0, 1, 2, ...).
GUARD_SEED_BASE = 7_919_000
#: The noise guard drives at most this many of the fastest candidates (besides the trained values).
GUARD_CANDIDATES = 3
_SECTION = "finetune"


@dataclass(frozen=True)
class FinetuneConfig:
    """How long and how widely to search."""

    budget_s: float = 40.0
    """Wall-clock seconds for the whole search (the person waits for it)."""
    max_evaluations: int = 200
    """Candidate sets of values driven at most (the trained values included)."""
    popsize: int = 8
    """Candidates per CMA-ES generation (all driven in one sandbox call)."""
    sigma0: float = 0.35
    """CMA-ES's initial step, in box coordinates ([-1, 1] per constant)."""
    drive_steps: int = 200
    """Decision steps of each drive (8 s at the simulator's 25 decisions a second): a few bends
    from each start; four starts spread over the demonstrations cover about a lap."""
    max_starts: int = 4
    """At most this many of the demonstrations' starts are driven per candidate."""
    seed: int = 0
    processes: int = 1
    """Sandbox children driving a generation's candidates at once (one per core to spare)."""
    guard_drives: int = 0
    """Noisy drives of the noise guard (the module's text); 0: no guard."""

    def __post_init__(self) -> None:
        if not (self.budget_s > 0 and self.max_evaluations >= 2 and self.popsize >= 2
                and 0 < self.sigma0 <= 1 and 1 <= self.drive_steps <= 5000
                and self.max_starts >= 1 and self.processes >= 1
                and 0 <= self.guard_drives <= 64):
            raise ValueError(f"fine-tuning settings out of range: {self}")


@dataclass
class Change:
    """One tuned constant: its trained and tuned values (as the structure uses them), in words."""

    name: str
    before: float
    after: float
    label: str
    words: str
    shown: bool = True
    """False when the change is under `REPORT_SHARE` or the page's rounding hides it."""

    @property
    def share(self) -> float:
        return abs(self.after - self.before) / max(abs(self.before), 1e-9)


@dataclass
class FinetuneResult:
    artifact: bytes
    improved: bool
    score_before: float
    score_after: float
    evaluations: int
    generations: int
    seconds: float
    tuned: list[str]
    held: list[str]
    changes: list[Change] = field(default_factory=list)
    message: str = ""
    seconds_per_evaluation: float = 0.0
    guard_before: float | None = None
    """The noise guard's score of the trained values (None without the guard)."""
    guard_after: float | None = None
    """The noise guard's score of the kept candidate (None if none was kept)."""
    guard_rejected: int = 0
    """Candidates faster without noise that the guard turned down."""
    guard_seconds: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out.pop("artifact")
        out["messages"] = self.messages()
        return out

    def messages(self) -> list[str]:
        """The sentences a person reads: the overall one, then the largest changes."""
        if not self.message:
            return []
        named = [change.words for change in self.changes[:NAMED_CHANGES]]
        rest = len(self.changes) - len(named)
        if rest > 0:
            named.append(f"It also adjusted {rest} other number{'s' if rest > 1 else ''} a "
                         "little.")
        return [self.message, *named]


# --- the box -------------------------------------------------------------------------------


def _softplus(value: float) -> float:
    return max(value, 0.0) + math.log1p(math.exp(-abs(value)))


def _inverse_softplus(value: float) -> float:
    # log(e^v - 1), exact for large v without overflow
    return value + math.log(-math.expm1(-value)) if value > 0 else -60.0


def used_value(form: str, raw: float) -> float:
    """The number the structure computes with (param_forms.effective_value; a square keeps the
    sign it is stored with, since it means a signed speed)."""
    if form == "softplus":
        return _softplus(raw)
    if form == "exp":
        return math.exp(min(raw, 700.0))
    if form == "abs":
        return abs(raw)
    return raw


def stored_value(form: str, used: float, like: float) -> float:
    """The stored number that gives `used` (`like` is the trained stored value, for a sign)."""
    if form == "softplus":
        return _inverse_softplus(used)
    if form == "exp":
        return math.log(used)
    if form == "abs":
        return math.copysign(used, like) if like else used
    return used


@dataclass(frozen=True)
class Box:
    """The constants tuned, their trained stored and used values, and their forms."""

    names: tuple[str, ...]
    trained: tuple[float, ...]  # stored values
    used: tuple[float, ...]
    forms: tuple[str, ...]

    def values(self, z: Sequence[float] | np.ndarray) -> dict[str, float]:
        """Stored values for box coordinates `z` (clipped to [-1, 1])."""
        out = {}
        for name, like, used, form, zi in zip(self.names, self.trained, self.used, self.forms,
                                             z, strict=True):
            out[name] = stored_value(form, used * FACTOR ** float(np.clip(zi, -1.0, 1.0)), like)
        return out

    def used_values(self, z: Sequence[float] | np.ndarray) -> dict[str, float]:
        return {name: used * FACTOR ** float(np.clip(zi, -1.0, 1.0))
                for name, used, zi in zip(self.names, self.used, z, strict=True)}


def scalar_params(params: dict[str, Any]) -> dict[str, float]:
    """The scalar constants of a parameter dict (0-d or one-element), as floats."""
    out = {}
    for name, value in params.items():
        while isinstance(value, list) and len(value) == 1:
            value = value[0]
        if isinstance(value, int | float) and not isinstance(value, bool):
            out[name] = float(value)
    return out


def build_box(learned: dict[str, Any], forms: dict[str, str], trainable: Sequence[str]
              ) -> tuple[Box, list[str]]:
    """(the box of the tuned constants, the names held and why in a word each)."""
    names, trained, used, kinds, held = [], [], [], [], []
    for name, raw in scalar_params(learned).items():
        form = forms.get(name, "signed")
        value = used_value(form, raw)
        if name in HELD or name not in trainable or form == "mixed" or abs(value) < MIN_SIZE \
                or not math.isfinite(value):
            held.append(name)
            continue
        names.append(name)
        trained.append(raw)
        used.append(value)
        kinds.append(form)
    return Box(tuple(names), tuple(trained), tuple(used), tuple(kinds)), held


# --- the plain words -------------------------------------------------------------------------

ROAD_WIDTH = 0.4
#: name -> (label, how its number reads, the lead when it went up, when it went down).
WORDS: dict[str, tuple[str, str, str, str]] = {
    "v_corner": ("corner speed", "speed", "take bends faster", "take bends slower"),
    "v_straight": ("speed on straights", "speed", "go faster on straights",
                   "go slower on straights"),
    "v_target": ("target speed", "speed", "aim for a higher speed", "aim for a lower speed"),
    "v_grass": ("speed on the grass", "speed", "hurry back from the grass",
                "go back to the road more slowly"),
    "gas_gap": ("speed gap for full gas", "speed", "press the gas more gently",
                "press the gas sooner"),
    "brake_gap": ("speed gap for full braking", "speed", "brake more gently",
                  "brake harder sooner"),
    "brake_limit": ("firmest braking", "share", "brake harder", "brake more gently"),
    "look_base": ("look-ahead when standing", "distance", "look further ahead",
                  "look closer ahead"),
    "look_per_speed": ("extra look-ahead at full speed", "distance",
                       "look further ahead when fast", "look closer ahead when fast"),
    "look_width": ("width of the road it looks at", "number", "look at more of the road",
                   "look at less of the road"),
    "w_aim": ("steering towards the point it looks at", "number", "steer more firmly "
              "towards where it looks", "steer more gently towards where it looks"),
    "w_heading": ("turning with the direction of the road", "number",
                  "turn more with the road", "turn less with the road"),
    "w_damp": ("calming its own turning", "number", "calm its turning more",
               "calm its turning less"),
    "w_offset": ("steering back towards the middle", "number",
                 "steer back to the middle more firmly", "steer back to the middle more gently"),
    "w_grass": ("steering back harder on the grass", "number",
                "steer back from the grass harder", "steer back from the grass more gently"),
    "w_reach": ("braking early enough for bends", "number", "brake later for bends",
                "brake earlier for bends"),
    "w_traction": ("easing off the gas while steering", "number",
                   "ease off the gas more while steering", "keep more gas while steering"),
    "w_lookahead": ("steering towards the road further ahead", "number",
                    "steer more towards the road further ahead",
                    "steer less towards the road further ahead"),
    "w_corner_brake": ("braking extra before sharp corners", "number",
                       "brake more before sharp corners", "brake less before sharp corners"),
    "steer_limit": ("most it turns the wheels", "lock", "turn the wheels further",
                    "turn the wheels less far"),
}


def _reading(how: str, value: float) -> str:
    if how == "speed":
        return "full speed" if value > 1.0 else f"{max(0, round(value * 100))}"
    if how == "distance":
        return f"{max(0.0, value) / ROAD_WIDTH:.1f} road widths"
    if how == "share":
        return f"{round(100 * value)}%"
    if how == "lock":
        return f"{round(100 * value / 0.4)}% of full lock"
    return f"{0.0 if abs(value) < 0.005 else value:.2f}"


def describe_change(name: str, before: float, after: float) -> Change:
    """'it learned to take bends faster: corner speed 35 -> 48' for one constant."""
    label, how, up, down = WORDS.get(
        name, (name.replace("_", " "), "number", f"raise {name.replace('_', ' ')}",
               f"lower {name.replace('_', ' ')}"))
    lead = up if abs(after) > abs(before) else down
    old, new = _reading(how, before), _reading(how, after)
    words = f"Practising on your track, it learned to {lead}: {label} {old} \u2192 {new}."
    shown = old != new and abs(after - before) > REPORT_SHARE * max(abs(before), 1e-9)
    return Change(name, before, after, label, words, shown)


# --- driving candidates (the sandbox child) ----------------------------------------------------


def _drive_candidates(artifact: bytes, candidates: list[dict[str, float]], runs: list[Any]
                      ) -> list[list[list[float]]]:
    """Sandbox body: per candidate, per run, [progress, off-road seconds, seconds driven]; []
    for a candidate whose values make the structure return a bad action."""
    import torch

    from interpretrt.carracing.rollout import PolicyOutputError
    from interpretrt.carracing.suite import run_lockstep
    from interpretrt.policy.artifact import load_artifact
    from interpretrt.policy.loading import model_from_artifact
    from interpretrt.policy.runtime import as_batch_policy

    model = model_from_artifact(load_artifact(artifact))
    params = {name.removeprefix("core."): p for name, p in model.named_parameters()}
    policy = as_batch_policy(model)
    out: list[list[list[float]]] = []
    for values in candidates:
        with torch.no_grad():
            for name, value in values.items():
                params[name].fill_(value)
        try:
            results = run_lockstep(policy, runs, batch=len(runs))
        except PolicyOutputError:
            out.append([])
            continue
        out.append([[float(r.progress), float(r.off_track_s), float(r.time_s)]
                    for r in results])
    return out


def _trainable(artifact: bytes) -> list[str]:
    """Sandbox body: the names of the structure's parameters that training may move."""
    from interpretrt.policy.artifact import load_artifact
    from interpretrt.policy.loading import model_from_artifact

    model = model_from_artifact(load_artifact(artifact))
    return [name.removeprefix("core.") for name, p in model.named_parameters()
            if p.requires_grad]


def _limits(runs: Sequence[Any], candidates: int) -> SandboxLimits:
    """Room for every drive of the chunk (as `suite` sizes an evaluation chunk's)."""
    defaults = SandboxLimits()
    steps = sum(run.max_steps for run in runs) * candidates
    cpu = max(defaults.cpu_seconds, 30.0 + steps * 0.005)
    return defaults.model_copy(update={"cpu_seconds": cpu,
                                       "wall_seconds": max(defaults.wall_seconds, 3 * cpu)})


Drives = list[tuple[float, float, float]]


def drive_candidates(artifact: bytes, candidates: list[dict[str, float]], runs: Sequence[Any],
                     processes: int = 1) -> list[Drives | None]:
    """Drive each candidate set of stored values over `runs`, `processes` sandbox children at
    once (the candidates split between them); per candidate the checked (progress, off-road
    seconds, seconds driven) of each run, or None for a candidate the structure fails with."""
    if processes > 1 and len(candidates) > 1:
        from concurrent.futures import ThreadPoolExecutor

        pieces = [candidates[i::processes] for i in range(min(processes, len(candidates)))]
        with ThreadPoolExecutor(max_workers=len(pieces)) as pool:  # threads only wait
            answers = list(pool.map(lambda piece: drive_candidates(artifact, piece, runs),
                                    pieces))
        out: list[Drives | None] = [None] * len(candidates)
        for i, answer in enumerate(answers):
            out[i::len(pieces)] = answer
        return out
    return _drive_chunk(artifact, candidates, runs)


def _drive_chunk(artifact: bytes, candidates: list[dict[str, float]], runs: Sequence[Any]
                 ) -> list[Drives | None]:
    answer = run_sandboxed(_drive_candidates, artifact, candidates, list(runs),
                           result=list[list[list[float]]],
                           limits=_limits(runs, len(candidates)))
    if len(answer) != len(candidates):
        raise SandboxProtocolError("The fine-tuning drives sent back the wrong number of "
                                   "candidates.")
    out: list[Drives | None] = []
    for drives in answer:
        if not drives:
            out.append(None)
            continue
        if len(drives) != len(runs) or any(
                len(d) != 3 or not all(math.isfinite(v) for v in d) or abs(d[0]) > 1e6
                or not 0 <= d[1] <= 1e6 or not 0 <= d[2] <= 1e6 for d in drives):
            raise SandboxProtocolError("The fine-tuning drives sent back malformed figures.")
        out.append([(float(d[0]), float(d[1]), float(d[2])) for d in drives])
    return out


def score(drives: Drives | None) -> float:
    """Mean average speed over the drives (progress per second driven) minus the off-road
    penalty; -inf for a failure."""
    if drives is None:
        return -math.inf
    return float(np.mean([max(progress, 0.0) / max(seconds, 1e-6) - OFF_ROAD_PENALTY * off
                          for progress, off, seconds in drives]))


# --- the search ---------------------------------------------------------------------------------


def finetune_runs(track_seed: int, starts: Sequence[Any], config: FinetuneConfig) -> list[Any]:
    """The drives: the participant's track from (at most `max_starts` of) their starts."""
    from interpretrt.carracing.suite_conditions import RunSpec

    chosen, seen = [], set()
    for start in starts:
        key = repr(start)
        if key not in seen:
            seen.add(key)
            chosen.append(start)
    if not chosen:
        raise TrainingError("Fine-tuning needs at least one start to drive from.")
    step = max(1, len(chosen) // config.max_starts)
    chosen = chosen[::step][:config.max_starts]
    return [RunSpec("finetune", int(track_seed), start, max_steps=config.drive_steps, index=i)
            for i, start in enumerate(chosen)]


def guard_runs(runs: Sequence[Any], config: FinetuneConfig) -> list[Any]:
    """The noise guard's drives: the search's starts again, low noise then high, each drive
    with a noise seed of its own from `GUARD_SEED_BASE`."""
    from dataclasses import replace

    out = []
    for i in range(config.guard_drives):
        run = runs[i % len(runs)]
        level = ("low", "high")[(i // len(runs)) % 2]
        out.append(replace(run, condition="finetune_guard", noise=level,
                           noise_seed=GUARD_SEED_BASE + i, index=i))
    return out


def _guarded(artifact: bytes, box: Box, found: list[tuple[float, Any]], runs: Sequence[Any],
             config: FinetuneConfig, result: FinetuneResult) -> tuple[float, Any] | None:
    """The fastest of the best candidates (`found`: noise-free score, z) that is not worse than
    the trained values on the guard's noisy drives; None if all are."""
    started = time.perf_counter()
    top = sorted(found, key=lambda item: -item[0])[:GUARD_CANDIDATES]
    noisy = guard_runs(runs, config)
    scores = [score(d) for d in drive_candidates(
        artifact, [{}] + [box.values(z) for _, z in top], noisy, config.processes)]
    result.guard_before = scores[0]
    kept = None
    for (clean, z), guarded in zip(top, scores[1:], strict=True):
        if guarded >= scores[0]:
            kept, result.guard_after = (clean, z), guarded
            break
        result.guard_rejected += 1
    result.guard_seconds = time.perf_counter() - started
    return kept


def finetune(artifact: bytes, track_seed: int, starts: Sequence[Any],
             config: FinetuneConfig | None = None,
             progress: Callable[[float, str], None] | None = None) -> FinetuneResult:
    """Tune a trained structure's constants for speed on its track (see the module's text).

    `progress(share, message)` hears after each generation how much of the budget is used.
    """
    import cma

    from interpretrt.policy.artifact import load_artifact, save_artifact
    from interpretrt.policy.drives import check_artifact
    from interpretrt.policy.param_forms import parameter_forms

    config = config or FinetuneConfig()
    started = time.perf_counter()
    check_artifact(artifact)
    loaded = load_artifact(artifact)
    if loaded.kind != "structured":
        raise TrainingError(f"Only a structure can be fine-tuned, not a {loaded.kind} policy.")
    runs = finetune_runs(track_seed, starts, config)
    trainable = run_sandboxed(_trainable, artifact, result=list[str])
    box, held = build_box(loaded.learned_params, parameter_forms(loaded.code), trainable)
    (base_drives,) = drive_candidates(artifact, [{}], runs)
    base = score(base_drives)
    result = FinetuneResult(artifact=artifact, improved=False, score_before=base,
                            score_after=base, evaluations=1, generations=0, seconds=0.0,
                            tuned=list(box.names), held=held)
    if not box.names:
        result.seconds = time.perf_counter() - started
        return result
    options = {"bounds": [-1.0, 1.0], "popsize": config.popsize, "seed": config.seed + 1,
               "verbose": -9, "CMA_diagonal": len(box.names) > 16}
    search = cma.CMAEvolutionStrategy([0.0] * len(box.names), config.sigma0, options)
    best_z, best = np.zeros(len(box.names)), base
    found: list[tuple[float, Any]] = []  # every candidate that beat the trained values enough
    searching = time.perf_counter()
    while (result.evaluations + config.popsize <= config.max_evaluations
           and not search.stop()):
        # a generation is started only if it should end within the budget
        per_generation = (time.perf_counter() - searching) / max(1, result.generations)
        if time.perf_counter() - started + per_generation > config.budget_s:
            break
        zs = search.ask()
        scores = [score(d) for d in drive_candidates(
            artifact, [box.values(z) for z in zs], runs, config.processes)]
        search.tell(zs, [-s if math.isfinite(s) else 1e9 for s in scores])
        result.evaluations += len(zs)
        result.generations += 1
        found += [(s, np.asarray(z, dtype=float)) for s, z in zip(scores, zs, strict=True)
                  if s >= base + MIN_GAIN]
        top = int(np.argmax(scores))
        if scores[top] > best:
            best, best_z = scores[top], np.asarray(zs[top], dtype=float)
        if progress is not None:
            used = max((time.perf_counter() - started) / config.budget_s,
                       result.evaluations / config.max_evaluations)
            progress(min(1.0, used), f"practising on your track: {result.evaluations} short "
                                     f"drives, average speed {base:.0f} -> {max(best, base):.0f}")
    result.seconds_per_evaluation = (time.perf_counter() - started) / max(1, result.evaluations)
    if best >= base + MIN_GAIN and config.guard_drives:
        kept = _guarded(artifact, box, found, runs, config, result)
        if kept is None:
            result.seconds = time.perf_counter() - started
            result.message = (f"It practised on your track in the simulator "
                              f"({result.evaluations} short drives) and found faster numbers, "
                              "but they drove worse when the controls were a little shaky, so "
                              "its numbers stay as it learned them from you.")
            return result
        best, best_z = kept
    result.seconds = time.perf_counter() - started
    if best < base + MIN_GAIN:
        result.message = (f"It practised on your track in the simulator ({result.evaluations} "
                          "short drives) and found nothing faster that keeps to your "
                          "instructions, so its numbers stay as it learned them from you.")
        return result
    tuned = box.values(best_z)
    used_after = box.used_values(best_z)
    result.improved, result.score_after = True, best
    changes = [describe_change(name, used, used_after[name])
               for name, used in zip(box.names, box.used, strict=True)]
    # largest first; a change the page's own rounding cannot show is no change to a reader
    result.changes = sorted((c for c in changes if c.shown), key=lambda c: -c.share)
    result.message = (f"After learning from your drives it practised on your track in the "
                      f"simulator ({result.evaluations} short drives) and became faster there: "
                      f"average speed on those drives {base:.0f} \u2192 {best:.0f}, every "
                      f"number within {FACTOR:g} times what it learned from you.")
    result.artifact = save_artifact(_tuned_artifact(loaded, tuned, result))
    return result


def _tuned_artifact(loaded: Any, tuned: dict[str, float], result: FinetuneResult) -> Any:
    """The artefact with the tuned stored values (weights and `learned_params`) and the words."""
    import torch

    weights = dict(loaded.weights)
    learned = dict(loaded.learned_params)
    for name, value in tuned.items():
        key = f"core.{name}"
        if key not in weights:
            raise TrainingError(f"The structure has no weight {key!r} to fine-tune.")
        weights[key] = torch.full_like(weights[key], value)
        learned[name] = weights[key].tolist()
    loaded.weights, loaded.learned_params = weights, learned
    loaded.sections = {**loaded.sections, _SECTION: {
        "messages": result.messages(),
        "changes": [asdict(change) for change in result.changes],
        "score_before": result.score_before, "score_after": result.score_after}}
    return loaded
