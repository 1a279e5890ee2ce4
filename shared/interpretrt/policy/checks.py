"""`check_structure`: is this structure safe to run, well-formed, trainable and sane?

1. Validation (`validation.validate_code`): refused code never runs.
2. A dry run in a sandbox child, which sends back numbers only (`_DryRun`): the output on a batch
   of ordinary states, the probes' actions, which parameters get a gradient, the initial values.
   The checks are made here, in the parent, on those numbers (the output is (B, 3), finite and
   of a sane size), so structure code cannot fake them by patching torch in the child.
3. Probes on synthetic driving states (`interpretrt.carracing.observation.synthetic_observation`):
   standing still on a straight, at the left and right edges of the road, on the grass, entering a
   hairpin at speed, crawling through a hairpin. A structure that would never move off the line,
   that steers away from the road, or whose speed target collapses in a hairpin (a hand-written
   prototype stopped for good there because its target speed went to zero) gets a warning a
   person can read. Warnings never refuse a structure; an error does.

Sign conventions: CarRacing's steer is the front wheels' target angle in radians, positive to the
right (full lock at 0.4); a tile's `x > 0` means the car is LEFT of the centre, so at the left edge
a sane policy steers right (steer > 0).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict
from safetensors.torch import load as load_tensors

from interpretrt.carracing.spaces import ACTION_HIGH, ACTION_LOW
from interpretrt.policy import wire
from interpretrt.policy.errors import CodeRejected, SandboxError, StructureFailed
from interpretrt.policy.sandbox import SandboxLimits, run_sandboxed
from interpretrt.policy.training import BCConfig, too_slow
from interpretrt.policy.validation import FEATURES_CLASS, POLICY_CLASS, validate_code

DRY_RUN_BATCH = 64
# Larger outputs mean something blows up: actions lie in [-1, 1], features are normalised.
MAX_OUTPUT = 1e6
GAS_TO_MOVE = 0.05
STEER_MARGIN = 0.01


def default_check_limits() -> SandboxLimits:
    """Tighter limits than training: a dry run and a few probes take well under a second."""
    return SandboxLimits(cpu_seconds=10, wall_seconds=20, memory_mb=1024)


@dataclass
class ProbeResult:
    """One synthetic state, the (clipped) action the structure took, and any warning."""

    name: str
    description: str
    steer: float
    gas: float
    brake: float
    warning: str | None = None


@dataclass
class StructureReport:
    """The verdict: `ok` (it can be trained and run) and what a person should read."""

    ok: bool
    error: str | None = None
    stage: str = "done"
    """Where it stopped: `validation`, `dry_run` or `done`."""
    warnings: list[str] = field(default_factory=list)
    parameters: dict[str, Any] = field(default_factory=dict)
    params_without_grad: list[str] = field(default_factory=list)
    probes: list[ProbeResult] = field(default_factory=list)
    call_mode: str = ""
    output_shape: list[int] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


# (name, description, synthetic_observation keyword arguments)
PROBE_STATES: tuple[tuple[str, str, dict[str, float]], ...] = (
    ("standstill_straight", "standing still in the middle of a straight",
     {"offset": 0.0, "heading": 0.0, "speed": 0.0, "curvature": 0.0}),
    ("left_edge", "at the left edge of a straight at speed 40",
     {"offset": 0.18, "heading": 0.0, "speed": 40.0, "curvature": 0.0}),
    ("right_edge", "at the right edge of a straight at speed 40",
     {"offset": -0.18, "heading": 0.0, "speed": 40.0, "curvature": 0.0}),
    ("grass_left", "on the grass left of the road at speed 30",
     {"offset": 0.32, "heading": 0.0, "speed": 30.0, "curvature": 0.0}),
    ("hairpin_fast", "entering a sharp left hairpin at speed 80",
     {"offset": 0.0, "heading": 0.0, "speed": 80.0, "curvature": 0.3}),
    ("hairpin_crawl", "crawling through a sharp left hairpin at speed 5",
     {"offset": 0.0, "heading": 0.0, "speed": 5.0, "curvature": 0.3}),
)


def check_structure(code: str, kind: str = "structured",
                    limits: SandboxLimits | None = None) -> StructureReport:
    """Validate, dry-run and probe structure code; never raises for a bad structure."""
    class_name = FEATURES_CLASS if kind == "feature_mlp" else POLICY_CLASS
    try:
        validate_code(code, class_name=class_name)
    except CodeRejected as exc:
        return StructureReport(ok=False, error=str(exc), stage="validation")
    return dry_run(code, kind=kind, limits=limits)


def dry_run(code: str, kind: str = "structured", limits: SandboxLimits | None = None,
            validate: bool = True) -> StructureReport:
    """The sandboxed part of the check. `validate=False` is for the sandbox's containment tests,
    which must prove the limits hold for code the validator would refuse."""
    try:
        raw = run_sandboxed(_dry_run_job, code, kind, validate, result=_DryRun,
                            limits=limits or default_check_limits())
    except StructureFailed as exc:
        return StructureReport(ok=False, error=_quote_line(str(exc), exc.line, code),
                               stage="dry_run")
    except SandboxError as exc:
        return StructureReport(ok=False, error=str(exc), stage="dry_run")
    return _report(raw, kind)


def _quote_line(message: str, line: int | None, code: str) -> str:
    """The message with the structure's own line quoted (the parent's copy of the code)."""
    lines = code.splitlines()
    if line is None or not 1 <= line <= len(lines) or not lines[line - 1].strip():
        return message
    return f"{message} The line reads: `{lines[line - 1].strip()[:120]}`"


class _DryRun(BaseModel):
    """What the dry-run child sends back: numbers and the structure's own names."""

    model_config = ConfigDict(extra="forbid", strict=True, arbitrary_types_allowed=True)

    call_mode: Literal["batched", "vmap", "loop"]
    parameters: bytes
    """The initial parameters, as safetensors bytes."""
    params_without_grad: list[wire.Name]
    params_with_bad_grad: list[wire.Name]
    """Parameters whose gradient is NaN or infinite on ordinary states."""
    step_seconds: float
    """The fastest of a few training steps (forward, loss, backward) on a full batch, on the
    wall clock."""
    step_cpu_seconds: float
    """The same step's CPU time (what it costs whatever else the machine runs)."""
    output: wire.array("float32", (DRY_RUN_BATCH, None))  # type: ignore[valid-type]  # run-time type
    probe_actions: wire.array("float32", (len(PROBE_STATES), 3)) | None  # type: ignore[valid-type]  # as above


def _report(raw: _DryRun, kind: str) -> StructureReport:
    try:
        tensors: dict[str, Any] | None = load_tensors(raw.parameters)
    except Exception:  # noqa: BLE001 - any malformed file is the same refusal
        tensors = None
    if tensors is None or not all(wire.is_name(name) for name in tensors):
        return StructureReport(ok=False, stage="dry_run", error="The dry run sent back "
                               "parameters that are not a valid safetensors file of named "
                               "parameters.")
    parameters = {name.removeprefix("core."): tensor.tolist() for name, tensor in tensors.items()}
    report = StructureReport(
        ok=True, parameters=parameters, call_mode=raw.call_mode,
        params_without_grad=[n for n in raw.params_without_grad if n in parameters],
        output_shape=list(raw.output.shape),
    )
    report.error = (_output_error(raw.output, kind) or _gradient_error(raw, parameters)
                    or _speed_error(raw.step_cpu_seconds, raw.step_seconds))
    if report.error is not None:
        report.ok, report.stage = False, "dry_run"
        return report
    if raw.probe_actions is not None:
        report.probes = [ProbeResult(**probe) for probe in _probes(raw.probe_actions)]
    report.warnings = _warnings(report, kind, raw.probe_actions is None)
    return report


def _output_error(output: np.ndarray, kind: str) -> str | None:
    """Checked here, on the numbers the child sent: shape, finite, a sane magnitude."""
    if kind != "feature_mlp" and output.shape[1] != 3:
        return (f"The structure's output has {output.shape[1]} columns; it must give 3 actions "
                "(steer, gas, brake) for each state.")
    if output.shape[1] == 0:
        return "The feature layer's output has no columns; it must give at least one feature."
    if not np.isfinite(output).all():
        return ("The structure's output contains NaN or infinite values on ordinary driving "
                "states; look for a division by zero or a log of zero.")
    largest = float(np.abs(output).max())
    if largest > MAX_OUTPUT:
        return (f"The structure's output reaches {largest:.3g} on ordinary driving states; "
                f"values beyond {MAX_OUTPUT:.0e} mean something blows up (actions lie in "
                "[-1, 1]).")
    return None


def _gradient_error(raw: _DryRun, parameters: dict[str, Any]) -> str | None:
    bad = [name for name in raw.params_with_bad_grad if name.removeprefix("core.") in parameters]
    if not bad:
        return None
    names = ", ".join(f"`{name.removeprefix('core.')}`" for name in bad[:5])
    return (f"Training would blow up: the gradient of {names} is NaN or infinite on ordinary "
            "driving states; look for a square root, log or division at zero.")


def _speed_error(step_cpu_seconds: float, step_seconds: float) -> str | None:
    """Judged against the default budget as training judges it (CPU time, and the wall clock
    against a looser bound), so a structure that passes here also trains."""
    refusal = too_slow(step_cpu_seconds, step_seconds, BCConfig())
    return None if refusal is None else str(refusal)


def _warnings(report: StructureReport, kind: str, probes_skipped: bool) -> list[str]:
    warnings = []
    if report.call_mode == "loop":
        warnings.append("The structure only works on one sample at a time and cannot be "
                        "vectorised; training it will be slow.")
    if probes_skipped and kind != "feature_mlp":
        warnings.append("The driving probes were skipped: the synthetic observations are not "
                        "available in this installation.")
    if report.params_without_grad:
        names = ", ".join(f"`{name}`" for name in report.params_without_grad)
        warnings.append(
            f"Training cannot change {names}: no gradient reaches them from the output on "
            "typical states (unused, detached, or behind a step function)."
        )
    if not report.parameters and report.ok:
        warnings.append("The structure has no trainable parameters, so the demonstrations "
                        "cannot change how it drives.")
    warnings.extend(probe.warning for probe in report.probes if probe.warning)
    return warnings


# --- the child side ------------------------------------------------------------------------


def _dry_run_job(code: str, kind: str, validate: bool) -> dict[str, Any]:
    import torch
    from safetensors.torch import save as save_tensors

    from interpretrt.policy.runtime import (
        PolicyModel,
        call_module,
        detect_call_mode,
        load_structure,
        probe_inputs,
    )

    class_name = FEATURES_CLASS if kind == "feature_mlp" else POLICY_CLASS
    core = load_structure(code, class_name, validate=validate)
    mode = detect_call_mode(core, width=None if kind == "feature_mlp" else 3)
    parameters = {name: p.detach().contiguous().clone() for name, p in core.named_parameters()}
    tiles, indicators = probe_inputs(batch=DRY_RUN_BATCH, seed=1)
    out = call_module(core, mode, tiles, indicators)
    trainable = {name: p for name, p in core.named_parameters() if p.requires_grad}
    without_grad, bad_grad = list(trainable), []
    target = torch.randn(out.shape, generator=torch.Generator().manual_seed(2))
    loss = torch.nn.functional.mse_loss(out, target)
    if loss.requires_grad and trainable:
        grads = torch.autograd.grad(loss, list(trainable.values()), allow_unused=True)
        named = list(zip(trainable, grads, strict=True))
        without_grad = [name for name, grad in named
                        if grad is None or not bool(torch.any(grad != 0))]
        bad_grad = [name for name, grad in named
                    if grad is not None and not bool(torch.isfinite(grad).all())]
    step_cpu_seconds, step_seconds = _time_training_step(core, mode, list(trainable.values()))
    return {
        "call_mode": mode, "parameters": save_tensors(parameters),
        "params_without_grad": without_grad, "params_with_bad_grad": bad_grad,
        "step_seconds": step_seconds, "step_cpu_seconds": step_cpu_seconds,
        "output": out.detach().to(torch.float32).contiguous().numpy(),
        "probe_actions": _probe_actions(PolicyModel(core, mode=mode)) if kind != "feature_mlp"
        else None,
    }


def _time_training_step(core: Any, mode: str, trainable: list[Any]) -> tuple[float, float]:
    """The fastest of three steps on a full batch, (CPU seconds, wall seconds): what each of
    training's batches will cost.

    It stops at the first step that alone would blow the training budget.
    """
    import time

    import torch

    from interpretrt.policy.runtime import call_module, probe_inputs

    config = BCConfig()
    tiles, indicators = probe_inputs(batch=config.batch_size, seed=3)
    fastest_cpu = fastest = math.inf
    for _ in range(3):
        start, cpu_start = time.perf_counter(), time.process_time()
        out = call_module(core, mode, tiles, indicators)
        loss = torch.nn.functional.mse_loss(out, torch.zeros(out.shape))
        if loss.requires_grad and trainable:
            torch.autograd.grad(loss, trainable, allow_unused=True)
        fastest = min(fastest, time.perf_counter() - start)
        fastest_cpu = min(fastest_cpu, time.process_time() - cpu_start)
        if too_slow(fastest_cpu, fastest, config) is not None:
            break
    return fastest_cpu, fastest


def _probe_actions(model: Any) -> np.ndarray | None:
    """The raw (unclipped) actions on the probe states; None without the observation code."""
    import torch

    try:
        from interpretrt.carracing.observation import synthetic_observation
    except ImportError:
        return None
    states = [synthetic_observation(**kwargs) for _, _, kwargs in PROBE_STATES]
    tiles = torch.as_tensor(np.stack([tiles for tiles, _ in states]), dtype=torch.float32)
    indicators = torch.as_tensor(np.stack([ind for _, ind in states]), dtype=torch.float32)
    with torch.no_grad():
        actions: np.ndarray = model(tiles, indicators).to(torch.float32).contiguous().numpy()
        return actions


# --- the parent's judgement of the probes ------------------------------------------------------


def _probes(actions: np.ndarray) -> list[dict[str, Any]]:
    # Clipped as the runtime clips; a NaN stays NaN and is judged wrong.
    clipped = np.where(np.isfinite(actions), np.clip(actions, ACTION_LOW, ACTION_HIGH), actions)
    probes = {}
    for (name, description, _), action in zip(PROBE_STATES, clipped, strict=True):
        steer, gas, brake = (float(value) for value in action)
        probes[name] = {"name": name, "description": description, "steer": steer, "gas": gas,
                        "brake": brake, "warning": None}
    _judge(probes)
    return list(probes.values())


def judge_probe_actions(actions: np.ndarray) -> list[dict[str, Any]]:
    """The probes (`PROBE_STATES` order) judged from raw actions: each a dict with `name`,
    `description`, `steer`, `gas`, `brake` and `warning` (None when fine). The learned-values
    check (policy/learned_check.py) judges a trained model by these same rules."""
    return _probes(actions)


def _finite(*values: float) -> bool:
    return all(math.isfinite(value) for value in values)


def _judge(probes: dict[str, dict[str, Any]]) -> None:
    """Attach a plain-words warning to each probe whose action a driver would call wrong."""
    still = probes["standstill_straight"]
    if not _finite(still["gas"], still["brake"]) or still["gas"] < GAS_TO_MOVE or (
        still["brake"] >= still["gas"]
    ):
        still["warning"] = (
            f"Standing still on a straight, the agent gives gas {still['gas']:.2f} and brake "
            f"{still['brake']:.2f}: it would never move off the start line."
        )
    for name, side, want in (("left_edge", "left", "right"), ("right_edge", "right", "left"),
                             ("grass_left", "left", "right")):
        probe = probes[name]
        steer = probe["steer"]
        wrong = steer <= STEER_MARGIN if want == "right" else steer >= -STEER_MARGIN
        if not math.isfinite(steer) or wrong:
            where = "on the grass" if name.startswith("grass") else "at the edge"
            probe["warning"] = (
                f"{where.capitalize()} of the road on the {side}, the agent steers "
                f"{steer:+.2f} (positive is right): it should steer {want}, back onto the road."
            )
    crawl = probes["hairpin_crawl"]
    if not _finite(crawl["gas"]) or crawl["gas"] < GAS_TO_MOVE:
        crawl["warning"] = (
            f"Crawling through a hairpin at speed 5, the agent gives gas {crawl['gas']:.2f}: its "
            "target speed in sharp corners is about zero, so it would stop there for good."
        )
    fast, straight = probes["hairpin_fast"], probes["left_edge"]
    if _finite(fast["gas"], fast["brake"]) and fast["brake"] < 0.05 and fast["gas"] >= max(
        0.5, straight["gas"]
    ):
        fast["warning"] = (
            f"Entering a hairpin at speed 80, the agent gives gas {fast['gas']:.2f} and no "
            "brake: it does not slow down for sharp corners."
        )
