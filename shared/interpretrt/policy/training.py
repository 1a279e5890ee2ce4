"""Behaviour cloning, as in the paper's "Learning Details", fast.

The recipe: Adam at lr 1e-3, 800 batches of 512 (state, action) pairs sampled (with replacement)
across all used demonstrations whatever their size, MSE on the actions. Observations are already
in [-1, 1] by construction and are *not* rescaled: structure code is written against the
documented units. A structure starts from the weights its code sets; the MLP from a seeded random
initialisation.

Speed: every batch's indices come from one seeded `torch.randint` call up front, the data sit in
contiguous float32 tensors, and the loop does gather, forward, backward, step and nothing else, so
800 batches take well under a second on one core for a structure or the MLP.

Where it runs: every kind runs the whole loop inside one sandbox child (structure code never runs
in the caller; the MLP gets the same single-threaded, limited process), whose progress messages
reach the caller's `progress(batch, loss)` callback. `fit` is the loop itself, for callers that
are already inside a sandbox child. The child sends back weights (safetensors) and numbers
(`_Trained`); the parent checks them (finite loss curve and weights) and writes the artefact
itself, with the code it holds, so a structure cannot swap what gets stored.

Budgets: the loop stops at the first non-finite loss, at a batch slower than `batch_budget_s`,
and as soon as the batches so far show that the run would outlast `time_budget_s`, each with a
sentence that says so; the sandbox's CPU and wall-clock limits stay the last word. The budgets
count the child's CPU time, which is what the structure itself costs: the wall clock grows with
whatever else the machine runs, and a busy lab server (the load bench saw 27 ms a batch at load
11-25, within 15 % of the limit) must not refuse a good structure. A structure that waits
instead of computing is still caught, by the wall clock against `WALL_BUDGET_FACTOR` times the
budget.

Options beyond the paper (off by default): `step_scale="init"` scales each parameter's step by its
initial magnitude (Adam moves a parameter by at most ~lr per step, ~0.8 in 800 steps, so a gain
initialised at 10 barely moves otherwise); `keep_best=True` evaluates the loss on a fixed sample
every `eval_every` batches and keeps the best weights.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, fields
from typing import Any, Literal

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict, field_validator
from safetensors.torch import load as load_tensors
from safetensors.torch import save as save_tensors
from torch import nn

from interpretrt.policy import wire
from interpretrt.policy.artifact import PolicyArtifact, save_artifact
from interpretrt.policy.compiled_step import STEP_NOTE, StepNotCompiled, compile_step
from interpretrt.policy.errors import SandboxProtocolError, TrainingError, reportable
from interpretrt.policy.intent import Anchor, holdout_split
from interpretrt.policy.models import FeatureMLPPolicy, MLPPolicy
from interpretrt.policy.optim import LeanAdam
from interpretrt.policy.runtime import (
    PolicyModel,
    call_module,
    detect_call_mode,
    load_structure,
    probe_inputs,
)
from interpretrt.policy.sandbox import SandboxLimits, report_progress, run_sandboxed
from interpretrt.policy.validation import FEATURES_CLASS, POLICY_CLASS, validate_code

KINDS = ("structured", "mlp", "feature_mlp")
#: How many times the CPU budget a run may take on the wall clock before it counts as too slow:
#: room for a shared machine (2 cores, many jobs), yet a structure that sleeps in its forward is
#: refused within three batches rather than after the sandbox's wall-clock limit.
WALL_BUDGET_FACTOR = 4.0
ProgressFn = Callable[[int, float], None]
EVAL_SAMPLES = 4096


@dataclass
class BCConfig:
    """Behaviour-cloning hyperparameters (defaults: the paper's)."""

    lr: float = 1e-3
    """Adam's learning rate."""
    batch_size: int = 512
    """(state, action) pairs per batch, sampled with replacement across all demonstrations."""
    n_batches: int = 800
    """Batches to train for, regardless of how much data there is."""
    seed: int = 0
    """Seeds the batch order (which pairs each batch samples) and `keep_best`'s fixed sample."""
    init_seed: int = 0
    """Seeds the MLP's random initialisation (the MLP's and the feature-MLP head's). Apart from
    `seed` so that one can be varied with the other held: a new batch order on the same starting
    network, or a new network on the same batches."""
    mlp_inputs: str = "paper58"
    """MLP input layout: `paper58` (56 tile values, speed, heading) or `all63`."""
    hidden: int = 80
    """Hidden width of the MLP (and of the feature-MLP's head)."""
    step_scale: str = "none"
    """`none` (the paper) or `init`: each parameter's lr times max(1, its initial magnitude)."""
    keep_best: bool = False
    """Keep the weights with the lowest loss on a fixed sample, checked every `eval_every`."""
    eval_every: int = 50
    """Batches between checks when `keep_best` is on."""
    compiled_step: bool = True
    """Record forward and backward once and run them as a flat op list (policy/compiled_step.py,
    bit-identical to autograd, checked on the first two batches); False: eager autograd."""
    time_budget_s: float = 30.0
    """Stop early, saying so, when the batches so far show the run would take longer (a usual
    structure takes about a second for 800 batches)."""
    batch_budget_s: float = 2.0
    """Stop at the first batch that takes longer than this."""
    anchor: float = 0.0
    """Prior anchor (structures only; 0 = the paper): adds anchor x mean(((p - p0) / s)^2) over
    the parameters, p0 their restructured initial values (policy/intent.py). Set it with
    `intent.anchor_strength(instructions)`."""
    holdout: float = 0.0
    """Share of demonstration segments held out of training (0 = the paper); the weights with
    the lowest loss on them, the untrained start included, are kept."""
    segment_steps: int = 100
    """Length of a held-out segment in steps (4 s)."""

    def __post_init__(self) -> None:
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise TrainingError(f"lr must be a positive number, not {self.lr}.")
        for name in ("time_budget_s", "batch_budget_s"):
            if not getattr(self, name) > 0:
                raise TrainingError(f"{name} must be a positive number of seconds.")
        if not (self.anchor >= 0 and math.isfinite(self.anchor)):
            raise TrainingError(f"anchor must be 0 or a positive number, not {self.anchor}.")
        if not 0 <= self.holdout <= 0.5:
            raise TrainingError(f"holdout must be a share between 0 and 0.5, not "
                                f"{self.holdout}.")
        for name in ("batch_size", "n_batches", "eval_every", "hidden", "segment_steps"):
            if int(getattr(self, name)) < 1:
                raise TrainingError(f"{name} must be at least 1, not {getattr(self, name)}.")
        if self.mlp_inputs not in ("paper58", "all63"):
            raise TrainingError(f"mlp_inputs must be 'paper58' or 'all63', not "
                                f"{self.mlp_inputs!r}.")
        if self.step_scale not in ("none", "init"):
            raise TrainingError(f"step_scale must be 'none' or 'init', not {self.step_scale!r}.")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> BCConfig:
        names = {f.name for f in fields(cls)}
        return cls(**{key: value for key, value in data.items() if key in names})


@dataclass
class TrainResult:
    """What a training run produced."""

    kind: str
    loss_curve: list[float]
    artifact: bytes
    initial_params: dict[str, Any]
    learned_params: dict[str, Any]
    seconds: float
    call_mode: str = "batched"
    best_batch: int | None = None
    notes: list[str] = field(default_factory=list)
    step_mode: str = "eager"
    """How each batch ran: `compiled` (one recorded step, bit-identical) or `eager` autograd."""
    step_note: str | None = None
    """Why a step that could have been compiled was not (an experimenter's detail)."""
    validation: list[tuple[int, float]] = field(default_factory=list)
    """(batch, loss on the held-out segments); batch 0 is the untrained start."""
    held_out_steps: int = 0

    @property
    def final_loss(self) -> float:
        return self.loss_curve[-1] if self.loss_curve else float("nan")


def stack_arrays(demos: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tiles, indicators, actions) float32 from demonstrations or a (tiles, ind, act) tuple."""
    if isinstance(demos, tuple) and len(demos) == 3 and isinstance(demos[0], np.ndarray):
        tiles, indicators, actions = demos
    else:
        demos = list(demos)
        if not demos:
            raise TrainingError("There are no demonstrations to train on; mark at least one "
                                "demonstration as used.")
        tiles = np.concatenate([np.asarray(d.tiles) for d in demos])
        indicators = np.concatenate([np.asarray(d.indicators) for d in demos])
        actions = np.concatenate([np.asarray(d.actions) for d in demos])
    tiles, indicators, actions = (np.ascontiguousarray(a, dtype=np.float32)
                                  for a in (tiles, indicators, actions))
    n = tiles.shape[0]
    if n == 0:
        raise TrainingError("The demonstrations hold no steps; drive at least one step.")
    if tiles.shape[1:] != (8, 7) or indicators.shape != (n, 7) or actions.shape != (n, 3):
        raise TrainingError(
            f"Training data must be tiles (N, 8, 7), indicators (N, 7), actions (N, 3); got "
            f"{tiles.shape}, {indicators.shape}, {actions.shape}."
        )
    for name, array in (("tiles", tiles), ("indicators", indicators), ("actions", actions)):
        if not np.isfinite(array).all():
            raise TrainingError(f"The demonstrations' {name} contain NaN or infinite values.")
    return tiles, indicators, actions


def named_params(model: nn.Module) -> dict[str, Any]:
    """Parameter name -> value (a float or nested lists), names without the wrapper prefix."""
    out: dict[str, Any] = {}
    for name, param in model.named_parameters():
        short = name.removeprefix("core.")
        out[short] = param.detach().tolist()
    return out


def _optimizer(model: nn.Module, config: BCConfig) -> LeanAdam:
    # torch's fused Adam kernel without torch.optim's per-step Python (see policy/optim.py).
    params = [p for p in model.parameters() if p.requires_grad]
    if config.step_scale == "init":
        by_lr: dict[float, list[nn.Parameter]] = {}
        for p in params:
            lr = config.lr * max(1.0, float(p.detach().abs().mean()))
            by_lr.setdefault(lr, []).append(p)
        return LeanAdam([(group, lr) for lr, group in by_lr.items()])
    return LeanAdam([(params, config.lr)])


@dataclass
class FitOutcome:
    """What `fit` did: the loss per batch, the kept batch (keep_best) and how steps ran."""

    curve: list[float]
    best_batch: int | None = None
    step_mode: str = "eager"
    """`compiled` (see policy/compiled_step.py) or `eager` (autograd)."""
    step_note: str | None = None
    """Why the step stayed eager, when compiling was asked for."""
    compile_seconds: float = 0.0
    validation: list[tuple[int, float]] = field(default_factory=list)
    """(batch, loss on the held-out segments), batch 0 being the untrained start."""
    held_out_steps: int = 0


def fit(
    model: nn.Module,
    arrays: tuple[np.ndarray, np.ndarray, np.ndarray],
    config: BCConfig,
    progress: ProgressFn | None = None,
    progress_every: int = 1,
) -> FitOutcome:
    """Train `model` in place.

    `progress(batch, loss)` is called after every `progress_every` batches and after the last.
    """
    tiles, indicators, actions = (torch.from_numpy(a) for a in arrays)
    n = tiles.shape[0]
    generator = torch.Generator().manual_seed(config.seed)
    split = holdout_split(n, config.holdout, config.segment_steps, config.seed)
    if split is None:
        batches = torch.randint(0, n, (config.n_batches, config.batch_size), generator=generator)
    else:  # batches only ever draw from the segments kept for training
        train_rows = split[0]
        batches = train_rows[torch.randint(0, len(train_rows),
                                           (config.n_batches, config.batch_size),
                                           generator=generator)]
    losses = torch.empty(config.n_batches)
    if not any(p.requires_grad for p in model.parameters()):
        return FitOutcome(_frozen_curve(model, tiles, indicators, actions, batches, losses,
                                        config))
    optimizer = _optimizer(model, config)
    anchor = Anchor(optimizer.params, config.anchor) if config.anchor > 0 else None
    best: tuple[float, int, dict[str, torch.Tensor]] | None = None
    outcome = FitOutcome(curve=[])
    eval_set: tuple[torch.Tensor, ...] | None
    if split is not None:
        eval_set = tuple(t.index_select(0, split[1]) for t in (tiles, indicators, actions))
        outcome.held_out_steps = len(split[1])
        best = _keep_if_best(model, eval_set, 0, None, outcome.validation)  # the prior itself
    else:
        eval_set = _eval_set(tiles, indicators, actions, config) if config.keep_best else None
    inputs, method = _prepared(model, tiles, indicators)
    model.train()
    examples = [(tuple(tensor.index_select(0, index) for tensor in inputs),
                 actions.index_select(0, index))
                for index in (batches[:2] if config.compiled_step else [])]
    step_fn = _step_function(model, method, optimizer, config, outcome, examples, anchor)
    clock = _Budget(config)
    for step in range(config.n_batches):
        index = batches[step]
        loss = step_fn(tuple(tensor.index_select(0, index) for tensor in inputs),
                       actions.index_select(0, index))
        value = float(loss)
        if not math.isfinite(value):
            raise reportable("training.diverged", batch=step + 1)
        losses[step] = value
        clock.check(step + 1)
        if progress is not None and ((step + 1) % progress_every == 0
                                     or step + 1 == config.n_batches):
            progress(step + 1, value)
        if eval_set is not None and ((step + 1) % config.eval_every == 0
                                     or step + 1 == config.n_batches):
            best = _keep_if_best(model, eval_set, step + 1, best, outcome.validation)
    outcome.curve = losses.tolist()
    if best is not None:
        model.load_state_dict(best[2])
        outcome.best_batch = best[1]
    return outcome


def too_slow(cpu_per_batch: float, wall_per_batch: float, config: BCConfig) -> Exception | None:
    """The refusal when `n_batches` batches would outlast the budget: in CPU time against
    `time_budget_s`, or in wall time against `WALL_BUDGET_FACTOR` times it; None otherwise."""
    for per_batch, budget_s in ((cpu_per_batch, config.time_budget_s),
                                (wall_per_batch, WALL_BUDGET_FACTOR * config.time_budget_s)):
        projected = per_batch * config.n_batches
        if not (math.isfinite(per_batch) and per_batch >= 0) or projected > budget_s:
            return reportable("training.too_slow", seconds_per_batch=per_batch,
                              n_batches=config.n_batches, projected_s=projected,
                              budget_s=budget_s)
    return None


class _Budget:
    """The time budgets of one `fit`: per batch, and the whole run as projected so far (CPU
    time of this process, the wall clock only against a looser bound: see the module)."""

    def __init__(self, config: BCConfig) -> None:
        self.config = config
        self.start = time.perf_counter()
        self.cpu_start = self.cpu_last = time.process_time()

    def check(self, done: int) -> None:
        cpu = time.process_time()
        batch_s, self.cpu_last = cpu - self.cpu_last, cpu
        if batch_s > self.config.batch_budget_s:
            raise reportable("training.batch_too_slow", seconds=batch_s,
                             limit_s=self.config.batch_budget_s)
        # Three batches first: the first one also records the compiled step.
        if done < 3:
            return
        refusal = too_slow((cpu - self.cpu_start) / done,
                           (time.perf_counter() - self.start) / done, self.config)
        if refusal is not None:
            raise refusal


StepFn = Callable[[tuple[torch.Tensor, ...], torch.Tensor], torch.Tensor]


def _step_function(model: nn.Module, method: str, optimizer: LeanAdam, config: BCConfig,
                   outcome: FitOutcome, examples: list[tuple[tuple[torch.Tensor, ...],
                                                             torch.Tensor]],
                   anchor: Anchor | None = None) -> StepFn:
    """One batch's update, returning its loss: the compiled step where it can be, else eager.

    `examples` are the first batches: the step is recorded on one and checked on each. The
    `anchor`'s gradient is added to the actions' one the same way in both (policy/intent.py), so
    they stay bit-identical; the loss returned is the actions' MSE alone.
    """
    if config.compiled_step:
        start = time.perf_counter()
        try:
            compiled = compile_step(model, optimizer.params, examples, method)
        except StepNotCompiled as reason:
            outcome.step_note = str(reason)
        else:
            outcome.step_mode = "compiled"
            outcome.compile_seconds = time.perf_counter() - start

            def compiled_update(inputs: tuple[torch.Tensor, ...],
                                target: torch.Tensor) -> torch.Tensor:
                grads, loss = compiled(inputs, target)
                optimizer.step(grads if anchor is None else anchor.added(optimizer.params, grads))
                return loss

            return compiled_update
        outcome.compile_seconds = time.perf_counter() - start
    forward = model if method == "forward" else getattr(model, method)
    mse = nn.functional.mse_loss

    def eager_update(inputs: tuple[torch.Tensor, ...], target: torch.Tensor) -> torch.Tensor:
        loss = mse(forward(*inputs), target)
        optimizer.zero_grad()
        loss.backward()
        if anchor is None:
            optimizer.step()
        else:
            optimizer.step(anchor.added(optimizer.params, [p.grad for p in optimizer.params]))
        return loss.detach()

    return eager_update


def _prepared(model: nn.Module, tiles: torch.Tensor, indicators: torch.Tensor
              ) -> tuple[tuple[torch.Tensor, ...], str]:
    """The per-sample input tensors a batch gathers from, and the method that takes them.

    A model with `prepare_inputs` / `forward_prepared` (the MLP) turns the whole dataset into its
    own inputs once, so a batch skips that work; anything else (structure code) gets the raw
    (tiles, indicators) batch through its ordinary forward.
    """
    prepare = getattr(model, "prepare_inputs", None)
    if callable(prepare):
        return tuple(prepare(tiles, indicators)), "forward_prepared"
    return (tiles, indicators), "forward"


def _frozen_curve(model: nn.Module, tiles: torch.Tensor, indicators: torch.Tensor,
                  actions: torch.Tensor, batches: torch.Tensor, losses: torch.Tensor,
                  config: BCConfig) -> list[float]:
    clock = _Budget(config)
    with torch.no_grad():
        for step, index in enumerate(batches):
            out = model(tiles[index], indicators[index])
            losses[step] = nn.functional.mse_loss(out, actions[index])
            clock.check(step + 1)
    return losses.tolist()


def _eval_set(tiles: torch.Tensor, indicators: torch.Tensor, actions: torch.Tensor,
              config: BCConfig) -> tuple[torch.Tensor, ...]:
    generator = torch.Generator().manual_seed(config.seed + 1)
    n = tiles.shape[0]
    index = torch.randperm(n, generator=generator)[:EVAL_SAMPLES]
    return tiles[index], indicators[index], actions[index]


def _keep_if_best(model: nn.Module, eval_set: tuple[torch.Tensor, ...], step: int,
                  best: tuple[float, int, dict[str, torch.Tensor]] | None,
                  record: list[tuple[int, float]] | None = None,
                  ) -> tuple[float, int, dict[str, torch.Tensor]] | None:
    with torch.no_grad():
        loss = float(nn.functional.mse_loss(model(eval_set[0], eval_set[1]), eval_set[2]))
    if record is not None:
        record.append((step, loss))
    if math.isfinite(loss) and (best is None or loss < best[0]):
        return loss, step, copy.deepcopy(model.state_dict())
    return best


def build_model(kind: str, config: BCConfig, code: str | None = None,
                validate: bool = True) -> tuple[nn.Module, str, dict[str, str]]:
    """(model, call mode, artefact options) for a kind; structure kinds only in a sandbox."""
    if kind == "mlp":
        mlp = MLPPolicy(inputs=config.mlp_inputs, hidden=config.hidden, seed=config.init_seed)
        return mlp, "batched", {"mlp_inputs": config.mlp_inputs, "hidden": str(config.hidden)}
    if code is None:
        raise reportable("training.needs_code", kind=kind)
    if kind == "structured":
        core = load_structure(code, POLICY_CLASS, validate=validate)
        policy = PolicyModel(core)
        return policy, policy.mode, {}
    features = load_structure(code, FEATURES_CLASS, validate=validate)
    mode = detect_call_mode(features, width=None)
    with torch.no_grad():
        n_features = int(call_module(features, mode, *probe_inputs()).shape[1])
    model = FeatureMLPPolicy(features, n_features, feature_mode=mode, hidden=config.hidden,
                             seed=config.init_seed)
    return model, mode, {"n_features": str(n_features), "hidden": str(config.hidden)}


class _Trained(BaseModel):
    """What a training child sends back: weights and numbers, checked in the parent."""

    model_config = ConfigDict(extra="forbid", strict=True, arbitrary_types_allowed=True)

    weights: bytes
    """The trained state dict, as safetensors bytes (no metadata)."""
    initial: bytes
    """The parameters before training, as safetensors bytes."""
    parameters: list[wire.Name]
    """Which entries of the state dict are parameters (the rest are buffers)."""
    loss_curve: wire.array("float32", (None,))  # type: ignore[valid-type]  # made at run time
    call_mode: Literal["batched", "vmap", "loop"]
    best_batch: int | None
    seconds: float
    step_mode: Literal["compiled", "eager"]
    step_note: str | None
    """Checked here against `compiled_step.STEP_NOTE`: a note of any other shape is dropped."""
    n_features: int | None
    """The feature layer's width (feature_mlp only)."""
    validation: wire.array("float32", (None, 2))  # type: ignore[valid-type]  # made at run time
    """(batch, held-out loss) rows; none without `holdout`."""
    held_out_steps: int

    @field_validator("step_note")
    @classmethod
    def _known_note(cls, note: str | None) -> str | None:
        return note if note is not None and STEP_NOTE.fullmatch(note) else None


def _run(kind: str, code: str | None, arrays: tuple[np.ndarray, np.ndarray, np.ndarray],
         config_dict: dict[str, Any], progress: ProgressFn | None,
         progress_every: int = 1) -> dict[str, Any]:
    """Build and fit one model; the body of the sandboxed run (a `_Trained` as plain values)."""
    start = time.perf_counter()
    config = BCConfig.from_dict(config_dict)
    model, mode, options = build_model(kind, config, code)
    initial = {name: p.detach().clone() for name, p in model.named_parameters()}
    outcome = fit(model, arrays, config, progress, progress_every)
    return {
        "weights": save_tensors(_contiguous(model.state_dict())),
        "initial": save_tensors(_contiguous(initial)),
        "parameters": [name for name, _ in model.named_parameters()],
        "loss_curve": np.asarray(outcome.curve, dtype=np.float32),
        "call_mode": mode, "best_batch": outcome.best_batch,
        "seconds": time.perf_counter() - start, "step_mode": outcome.step_mode,
        "step_note": outcome.step_note,
        "n_features": int(options["n_features"]) if "n_features" in options else None,
        "validation": np.asarray(outcome.validation, dtype=np.float32).reshape(-1, 2),
        "held_out_steps": int(outcome.held_out_steps),
    }


def _sandboxed_prior(code: str, config_dict: dict[str, Any]) -> dict[str, Any]:
    """The sandbox child's body for `prior_artifact`: the structure as built, no training."""
    start = time.perf_counter()
    config = BCConfig.from_dict(config_dict)
    model, mode, _ = build_model("structured", config, code)
    params = {name: p.detach() for name, p in model.named_parameters()}
    return {
        "weights": save_tensors(_contiguous(model.state_dict())),
        "initial": save_tensors(_contiguous(params)),
        "parameters": list(params), "loss_curve": np.zeros(0, dtype=np.float32),
        "call_mode": mode, "best_batch": None, "seconds": time.perf_counter() - start,
        "step_mode": "eager", "step_note": None, "n_features": None,
        "validation": np.zeros((0, 2), dtype=np.float32), "held_out_steps": 0,
    }


def prior_artifact(code: str, sections: dict[str, Any] | None = None,
                   limits: SandboxLimits | None = None) -> bytes:
    """The artefact of a structure with its restructured initial values, untrained (what the
    person would drive with before any demonstration; the benches compare against it)."""
    validate_code(code, POLICY_CLASS)
    config = BCConfig()
    raw = run_sandboxed(_sandboxed_prior, code, config.to_dict(), result=_Trained,
                        limits=limits or budget_limits(config))
    artifact, _, _ = _package("structured", code, config, sections, {}, raw, untrained=True)
    return artifact


def _contiguous(tensors: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    return {name: t.detach().contiguous().clone() for name, t in tensors.items()}


def _sandboxed_run(kind: str, code: str | None, arrays: tuple[np.ndarray, np.ndarray, np.ndarray],
                   config_dict: dict[str, Any], every: int) -> dict[str, Any]:
    """The sandbox child's body; `every` 0 means nobody listens to progress."""

    def send(batch: int, loss: float) -> None:
        report_progress([batch, loss])

    return _run(kind, code, arrays, config_dict, send if every else None, max(1, every))


def _package(kind: str, code: str | None, config: BCConfig, sections: dict[str, Any] | None,
             options: dict[str, str], raw: _Trained, untrained: bool = False
             ) -> tuple[bytes, dict[str, Any], dict[str, Any]]:
    """Check what the child sent and write the artefact: (bytes, initial, learned params)."""
    weights = _tensors(raw.weights)
    initial = _tensors(raw.initial)
    curve = [float(value) for value in raw.loss_curve]
    if not all(math.isfinite(value) for value in curve) or len(curve) != (
            0 if untrained else config.n_batches):
        raise TrainingError("Training returned a loss curve that is not finite or not whole; "
                            "the structure's output may blow up.")
    bad = [name for name, t in weights.items() if not bool(torch.isfinite(t).all())]
    if bad or set(raw.parameters) - set(weights) or set(initial) != set(raw.parameters):
        raise TrainingError("Training produced weights that are not finite or do not match "
                            "the structure's parameters; the structure's output may blow up.")
    learned = {_short(name): weights[name].tolist() for name in raw.parameters}
    before = {_short(name): tensor.tolist() for name, tensor in initial.items()}
    artifact = PolicyArtifact(
        kind=kind, weights=weights, code=code or "",
        class_name={"structured": POLICY_CLASS, "feature_mlp": FEATURES_CLASS}.get(kind, ""),
        call_mode=raw.call_mode, sections=sections or {}, config=config.to_dict(),
        loss_curve=curve, initial_params=before, learned_params=learned, options=options,
    )
    return save_artifact(artifact), before, learned


def _tensors(data: bytes) -> dict[str, torch.Tensor]:
    try:
        tensors = dict(load_tensors(data))
    except Exception:  # noqa: BLE001 - any malformed file is the same protocol error
        tensors = {"": torch.zeros(0)}
    if not all(wire.is_name(name) for name in tensors):
        raise SandboxProtocolError("The training process sent back weights that are not a "
                                   "valid safetensors file of named parameters.")
    return tensors


def _short(name: str) -> str:
    return name.removeprefix("core.")


def _options(kind: str, config: BCConfig, raw: _Trained) -> dict[str, str]:
    """The artefact's model options: the parent's own, and the feature width it checked."""
    if kind == "mlp":
        return {"mlp_inputs": config.mlp_inputs, "hidden": str(config.hidden)}
    if kind == "structured":
        return {}
    if raw.n_features is None or not 1 <= raw.n_features <= 4096:
        raise SandboxProtocolError("The training process sent back no valid feature width.")
    return {"n_features": str(raw.n_features), "hidden": str(config.hidden)}


def train_in_process(kind: str, arrays: tuple[np.ndarray, np.ndarray, np.ndarray],
                     config: BCConfig, code: str | None = None) -> bytes:
    """`train`'s child path run in this process, through the same wire round trip and checks:
    the artefact bytes. For a caller that is a sandbox child already or the fork server
    (`warmup`); a structure kind refuses to load its code anywhere else."""
    _, body = wire.decode(wire.encode("result", _run(kind, code, arrays, config.to_dict(), None)))
    raw = wire.parse(_Trained, body)
    artifact, _, _ = _package(kind, code, config, None, _options(kind, config, raw), raw)
    return artifact


def budget_limits(config: BCConfig) -> SandboxLimits:
    """The sandbox's limits for one training run: the budget, enforced by the kernel as well.

    The loop's own budget check gives the sentence; these limits stop code that has got past
    Python and lies to that check (setup and packaging get a margin on top).
    """
    limits = SandboxLimits()
    return limits.model_copy(update={
        "cpu_seconds": min(limits.cpu_seconds, config.time_budget_s + 15.0),
        "wall_seconds": min(limits.wall_seconds,
                            WALL_BUDGET_FACTOR * config.time_budget_s + 30.0)})


def train(
    kind: str,
    demos: Sequence[Any] | tuple[np.ndarray, np.ndarray, np.ndarray],
    config: BCConfig | None = None,
    code: str | None = None,
    progress: ProgressFn | None = None,
    *,
    sections: dict[str, Any] | None = None,
    limits: SandboxLimits | None = None,
    progress_every: int = 1,
) -> TrainResult:
    """Behaviour-clone a policy of `kind` on `demos` (Demonstrations or a tuple of arrays).

    Structure kinds are validated here (raising `CodeRejected`) and trained in a sandbox child;
    `progress(batch, loss)` runs in this process after every `progress_every` batches.
    """
    if kind not in KINDS:
        raise TrainingError(f"kind must be one of {', '.join(KINDS)}, not {kind!r}.")
    config = config or BCConfig()
    if config.anchor > 0 and kind != "structured":
        raise TrainingError(f"anchor is for structures: a {kind} starts from random weights, "
                            f"which are no prior to hold it to; train it with anchor=0.")
    arrays = stack_arrays(demos)
    start = time.perf_counter()
    if kind != "mlp":
        if not code:
            raise TrainingError(f"Training a {kind} policy needs its structure code.")
        validate_code(code, POLICY_CLASS if kind == "structured" else FEATURES_CLASS)

    def forward_progress(payload: Any) -> None:
        if progress is not None and isinstance(payload, list) and len(payload) == 2:
            progress(int(payload[0]), float(payload[1]))

    # The MLP runs in a sandbox child too: it gets one torch thread there (two threads on a
    # shared two-core machine made it 20x slower) and the same code path as a structure.
    raw = run_sandboxed(
        _sandboxed_run, kind, code if kind != "mlp" else None, arrays, config.to_dict(),
        max(1, progress_every) if progress is not None else 0, result=_Trained,
        limits=limits or budget_limits(config), progress=forward_progress,
    )
    artifact, initial, learned = _package(kind, code, config, sections,
                                          _options(kind, config, raw), raw)
    notes = []
    if raw.call_mode == "loop":
        notes.append("The structure only works one sample at a time and could not be "
                     "vectorised; training it is slow.")
    return TrainResult(
        kind=kind, loss_curve=[float(v) for v in raw.loss_curve], artifact=artifact,
        initial_params=initial, learned_params=learned, seconds=time.perf_counter() - start,
        call_mode=raw.call_mode, best_batch=raw.best_batch, notes=notes,
        step_mode=raw.step_mode, step_note=raw.step_note,
        validation=[(int(b), float(v)) for b, v in raw.validation.tolist()],
        held_out_steps=raw.held_out_steps,
    )
