"""`interpret bench train`: how long 800 behaviour-cloning batches take, against the naive way.

In one run, each inside one sandbox child (one torch thread, as in production). The `*_s`
figures are CPU seconds of that child ("on one core", and robust to other processes competing
for the machine); `*_wall_s` are the wall-clock times of the same runs.

Each model's 800 batches run `repeats` times, interleaved, and the figures are the fastest run
(`*_runs_s` lists them all): on a shared machine the slower runs measure the neighbours.

* `structured_s`: 800 batches of 512 for a structured policy (the offline restructurer's
  structure for two common instructions when that part is installed, else a built-in sample);
* `mlp_s`: the same for the MLP baseline (58 -> 80 -> 3);
* both include compiling the training step once (`*_compile_s`, policy/compiled_step.py;
  `*_step` says whether it ran compiled or eager, `*_step_note` why not); `*_eager_s` is the same
  fit with eager autograd throughout, in the same run, and `*_compiled_speedup` the ratio;
* `naive_s`: a per-sample Python loop over the same structured model (one forward per pair, the
  batch's losses summed, then backward and step). It is far too slow to run 800 batches, so
  `naive_batches` batches are timed and the figure is scaled to 800 (`naive_measured_s` is what
  was measured);
* `speedup`: naive_s / structured_s;
* `offline_restructure_s`: the offline restructurer's latency once warm (None if not installed);
* end-to-end wall times of `train()` (sandbox start, data transfer and packaging included) and
  the cost of one empty sandbox call.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

BENCH_INSTRUCTIONS = ["slow down before sharp corners", "stay in the middle of the road"]
N_SAMPLES = 20_000
NAIVE_BATCHES = 4
#: Each model's 800 batches are timed this many times, interleaved; the figure is the fastest.
REPEATS = 3

# Used when the offline restructurer is not installed: a typical LLM-written structure.
BUILTIN_STRUCTURE = '''
import torch
from torch import nn


class RacecarPolicy(nn.Module):
    def __init__(self):
        super().__init__()
        self.w_x = nn.Parameter(torch.tensor(0.5))
        self.w_theta = nn.Parameter(torch.tensor(-0.4))
        self.w_head = nn.Parameter(torch.tensor(-0.1))
        self.v_corner = nn.Parameter(torch.tensor(0.3))
        self.v_straight = nn.Parameter(torch.tensor(0.5))
        self.k_gas = nn.Parameter(torch.tensor(0.5))
        self.k_brake = nn.Parameter(torch.tensor(0.5))

    def forward(self, tiles, indicators):
        near_x = tiles[:, 0:3, 0].mean(dim=1)
        ahead_theta = tiles[:, 1:5, 4].mean(dim=1)
        corner = tiles[:, :, 6].max(dim=1).values
        speed = indicators[:, 0]
        steer = self.w_x * near_x + self.w_theta * ahead_theta + self.w_head * indicators[:, 1]
        target = corner * self.v_corner + (1.0 - corner) * self.v_straight
        error = target - speed
        gas = torch.clamp(self.k_gas * error * 10.0, 0.0, 1.0)
        brake = torch.clamp(-self.k_brake * error * 10.0, 0.0, 1.0)
        return torch.stack([torch.clamp(steer, -1.0, 1.0), gas, brake], dim=1)
'''


def bench_arrays(n: int = N_SAMPLES, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Plausible observations and actions in the documented ranges."""
    rng = np.random.default_rng(seed)
    tiles = rng.uniform(-0.3, 0.3, (n, 8, 7)).astype(np.float32)
    tiles[:, :, 6] = (rng.random((n, 8)) > 0.8).astype(np.float32)
    indicators = rng.uniform(-0.5, 0.5, (n, 7)).astype(np.float32)
    indicators[:, 0] = rng.uniform(0.0, 0.9, n)
    actions = np.stack([rng.uniform(-1, 1, n), rng.uniform(0, 1, n), rng.uniform(0, 1, n)],
                       axis=1).astype(np.float32)
    return tiles, indicators, actions


def bench_structure() -> tuple[str, str]:
    """(code, where it came from)."""
    try:
        from interpretrt.restructurer.offline import OfflineRestructurer
    except ImportError:
        return BUILTIN_STRUCTURE, "built-in sample"
    try:
        return OfflineRestructurer().restructure(BENCH_INSTRUCTIONS).code, "offline restructurer"
    except Exception:  # noqa: BLE001 - a restructurer bug must not stop the training bench
        return BUILTIN_STRUCTURE, "built-in sample (the offline restructurer failed)"


def _time_in_child(code: str, arrays: tuple[np.ndarray, ...], naive_batches: int,
                   repeats: int) -> dict[str, Any]:
    """Inside a sandbox child: time fit() for both models (interleaved) and the naive loop."""
    import torch

    from interpretrt.policy.runtime import PolicyModel, load_structure
    from interpretrt.policy.training import BCConfig, build_model, fit

    variants = {"structured": ("structured", True), "mlp": ("mlp", True),
                "structured_eager": ("structured", False), "mlp_eager": ("mlp", False)}
    runs: dict[str, list[tuple[float, float, Any]]] = {name: [] for name in variants}
    for _ in range(repeats):
        for name, (kind, compiled) in variants.items():
            config = BCConfig(compiled_step=compiled)
            model, _, _ = build_model(kind, config, code if kind == "structured" else None)
            wall, cpu = time.perf_counter(), time.process_time()
            outcome = fit(model, arrays, config)  # type: ignore[arg-type]  # fit's three arrays
            runs[name].append((time.process_time() - cpu, time.perf_counter() - wall, outcome))
    figures: dict[str, Any] = {}
    for name, timings in runs.items():
        # the fastest run: what the code costs, with the least of the other tenants' noise
        cpu, wall, outcome = min(timings, key=lambda run: run[0])
        figures[f"{name}_s"] = cpu
        figures[f"{name}_wall_s"] = wall
        figures[f"{name}_runs_s"] = [round(run[0], 4) for run in timings]
        if not name.endswith("_eager"):
            figures[f"{name}_step"] = outcome.step_mode
            figures[f"{name}_step_note"] = outcome.step_note
            figures[f"{name}_compile_s"] = outcome.compile_seconds
    config = BCConfig()
    core = load_structure(code)
    policy = PolicyModel(core)
    tiles, indicators, actions = (torch.from_numpy(a) for a in arrays)
    optimizer = torch.optim.Adam(policy.parameters(), lr=config.lr)
    index = torch.randint(0, tiles.shape[0], (naive_batches, config.batch_size),
                          generator=torch.Generator().manual_seed(0))
    wall, cpu = time.perf_counter(), time.process_time()
    for batch in index.tolist():
        optimizer.zero_grad()
        loss = torch.zeros(())
        for j in batch:
            out = policy(tiles[j : j + 1], indicators[j : j + 1])
            loss = loss + ((out[0] - actions[j]) ** 2).mean()
        (loss / len(batch)).backward()
        optimizer.step()
    figures["naive_measured_s"] = time.process_time() - cpu
    figures["naive_measured_wall_s"] = time.perf_counter() - wall
    return figures


def _offline_latency() -> float | None:
    try:
        from interpretrt.restructurer.offline import OfflineRestructurer
    except ImportError:
        return None
    restructurer = OfflineRestructurer()
    restructurer.restructure(BENCH_INSTRUCTIONS)  # warm: the embedding model loads once
    runs = 5
    start = time.perf_counter()
    for _ in range(runs):
        restructurer.restructure(BENCH_INSTRUCTIONS)
    return (time.perf_counter() - start) / runs


def run_train_bench(naive_batches: int = NAIVE_BATCHES, samples: int = N_SAMPLES,
                    include_offline: bool = True, repeats: int = REPEATS) -> dict[str, Any]:
    """Every figure of the bench, measured in this run (see the module docstring)."""
    from interpretrt.policy.sandbox import SandboxLimits, run_sandboxed, warm_up
    from interpretrt.policy.training import BCConfig, train

    warm_up()
    start = time.perf_counter()
    run_sandboxed(_noop, result=None)
    sandbox_call_s = time.perf_counter() - start
    code, source = bench_structure()
    arrays = bench_arrays(samples)
    limits = SandboxLimits(cpu_seconds=600, wall_seconds=1200)
    figures = run_sandboxed(_time_in_child, code, arrays, naive_batches, max(1, repeats),
                            result=dict[str, float | str | None | list[float]], limits=limits)
    n_batches = BCConfig().n_batches
    naive_s = figures["naive_measured_s"] * n_batches / naive_batches
    ends = {}
    for kind in ("structured", "mlp"):
        start = time.perf_counter()
        train(kind, arrays, code=code if kind == "structured" else None)
        ends[f"{kind}_end_to_end_s"] = time.perf_counter() - start
    return {
        "structured_s": figures["structured_s"],
        "mlp_s": figures["mlp_s"],
        "naive_s": naive_s,
        "speedup": naive_s / figures["structured_s"],
        "offline_restructure_s": _offline_latency() if include_offline else None,
        "naive_measured_s": figures["naive_measured_s"],
        "structured_wall_s": figures["structured_wall_s"],
        "mlp_wall_s": figures["mlp_wall_s"],
        "structured_runs_s": figures["structured_runs_s"],
        "mlp_runs_s": figures["mlp_runs_s"],
        # the compiled step (policy/compiled_step.py) against eager autograd, same run
        "structured_step": figures["structured_step"],
        "structured_step_note": figures["structured_step_note"],
        "structured_compile_s": figures["structured_compile_s"],
        "structured_eager_s": figures["structured_eager_s"],
        "structured_compiled_speedup": figures["structured_eager_s"] / figures["structured_s"],
        "mlp_step": figures["mlp_step"],
        "mlp_compile_s": figures["mlp_compile_s"],
        "mlp_eager_s": figures["mlp_eager_s"],
        "mlp_compiled_speedup": figures["mlp_eager_s"] / figures["mlp_s"],
        "structured_eager_runs_s": figures["structured_eager_runs_s"],
        "mlp_eager_runs_s": figures["mlp_eager_runs_s"],
        "repeats": max(1, repeats),
        "naive_wall_s": figures["naive_measured_wall_s"] * n_batches / naive_batches,
        "naive_batches": naive_batches,
        "batches": n_batches,
        "batch_size": BCConfig().batch_size,
        "samples": int(arrays[0].shape[0]),
        "structure_source": source,
        **ends,
        "sandbox_call_s": sandbox_call_s,
    }


def _noop() -> None:
    return None
