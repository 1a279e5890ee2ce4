"""`interpret bench sim`: how fast our simulator runs against Gymnasium's stock CarRacing.

Holds `run_sim_bench(quick)`, which measures in one run: the stock `CarRacing-v3` step rate (it
renders a frame every step), our structured environment's step rate on one core, their ratio, and
the wall time of the evaluation suite for the expert BatchPolicy over both cores. Both rates are
counted in physics frames of 1/50 s, so the ratio compares simulated time per wall second.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

#: The training-track seed of the suite the bench runs (any seed would do; fixed for comparisons).
BENCH_TRAIN_SEED = 7


@dataclass(frozen=True)
class SimBenchResult:
    stock_steps_per_s: float
    steps_per_s: float
    ratio: float
    decision_steps_per_s: float
    frames_per_step: int
    suite_profile: str
    suite_rollouts: int
    suite_steps: int
    suite_seconds: float
    suite_frames_per_s: float
    suite_cpu_seconds: float
    processes: int

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def stock_frames_per_second(seconds: float) -> float:
    """Gymnasium's CarRacing-v3, one physics frame per step, a steady action."""
    import gymnasium as gym

    env = gym.make("CarRacing-v3")
    try:
        env.reset(seed=0)
        action = np.array([0.0, 0.3, 0.0], dtype=np.float32)
        return _rate(lambda: env.step(action), lambda: env.reset(seed=0), seconds)
    finally:
        env.close()


def our_decisions_per_second(seconds: float) -> float:
    """Our environment on one core, same steady action, restarted when an episode ends."""
    from interpretrt.carracing.rollout import EpisodeSlot

    slot = EpisodeSlot()
    try:
        slot.begin(0)
        action = np.array([0.0, 0.3, 0.0], dtype=np.float32)
        return _rate(lambda: slot.step(action), lambda: slot.begin(0), seconds)
    finally:
        slot.close()


def _rate(step: Any, restart: Any, seconds: float) -> float:
    """Steps per wall second of `step()`, restarting (untimed) whenever an episode ends."""
    steps, busy = 0, 0.0
    while busy < seconds:
        began = time.perf_counter()
        for _ in range(50):
            result = step()
            steps += 1
            if _episode_over(result):
                busy += time.perf_counter() - began
                restart()
                began = time.perf_counter()
        busy += time.perf_counter() - began
    return steps / busy


def _episode_over(result: Any) -> bool:
    if len(result) == 2:  # EpisodeSlot.step -> (done, info)
        return bool(result[0])
    return bool(result[2] or result[3])  # gymnasium step -> obs, reward, terminated, truncated


def suite_wall_time(profile: str, processes: int) -> tuple[int, int, float, float]:
    """(rollouts, decision steps, wall seconds, worker CPU seconds) of the suite for the expert
    BatchPolicy.

    The CPU time is what the workers spent, read from the finished children's rusage: on a
    machine shared with other work, CPU seconds / processes is the wall time it would take alone.
    """
    import functools
    import resource

    from interpretrt.carracing.suite import evaluate, suite_runs, teacher_batch_policy

    runs = suite_runs(BENCH_TRAIN_SEED, profile)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    began = time.perf_counter()
    results = evaluate(functools.partial(teacher_batch_policy, "expert"), runs,
                       processes=processes)
    seconds = time.perf_counter() - began
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return len(results), sum(r.steps for r in results), seconds, cpu


def run_sim_bench(quick: bool = False, processes: int = 2) -> SimBenchResult:
    """Measure everything; `quick` shortens the timings and uses the quick suite profile."""
    from interpretrt.carracing.rollout import FRAMES_PER_STEP

    # Interleaved rounds, best of each: on a machine shared with other work, the best round is
    # the closest to the rate alone, and both sides get the same chances.
    rounds, seconds = (1, 0.5) if quick else (3, 1.0)
    stock, decisions = 0.0, 0.0
    for _ in range(rounds):
        stock = max(stock, stock_frames_per_second(seconds))
        decisions = max(decisions, our_decisions_per_second(seconds))
    ours = decisions * FRAMES_PER_STEP
    profile = "quick" if quick else "paper"
    rollouts, steps, wall, cpu = suite_wall_time(profile, processes)
    return SimBenchResult(
        stock_steps_per_s=round(stock, 1), steps_per_s=round(ours, 1),
        ratio=round(ours / stock, 2), decision_steps_per_s=round(decisions, 1),
        frames_per_step=FRAMES_PER_STEP, suite_profile=profile, suite_rollouts=rollouts,
        suite_steps=steps, suite_seconds=round(wall, 2),
        suite_frames_per_s=round(steps * FRAMES_PER_STEP / wall, 1),
        suite_cpu_seconds=round(cpu, 2), processes=processes,
    )
