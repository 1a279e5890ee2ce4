"""The evaluation suite: run a policy over the paper's conditions and tabulate how it drove.

Holds `run_lockstep(policy, runs)` (one process steps many environments in lockstep with one
batched policy call per step), `evaluate(policy_factory, runs, processes=2)` (one such process per
core), `evaluate_artifact(artifact, runs)` (the same inside sandboxed children, for policies whose
code must not run in our process), `RunResult`, and the result tables (`results_table`,
`summarise`, `write_results`). The conditions themselves come from `suite_conditions`.

Why lockstep rather than Gymnasium's vector envs: one physics step is ~100 us, so the pipe of an
AsyncVectorEnv costs more than the step itself. Stepping many environments in one process and
calling the policy once per step for the whole batch keeps the cores on physics.
"""

from __future__ import annotations

import csv
import math
import multiprocessing
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from interpretrt.carracing.suite_conditions import (
    CONDITIONS,
    PROFILES,
    RunSpec,
    SuiteProfile,
    get_profile,
    suite_runs,
)

__all__ = [
    "CONDITIONS",
    "PROFILES",
    "RESULT_COLUMNS",
    "RunResult",
    "RunSpec",
    "SuiteProfile",
    "batch_teachers",
    "evaluate",
    "evaluate_artifact",
    "get_profile",
    "results_table",
    "run_lockstep",
    "suite_runs",
    "summarise",
    "teacher_batch_policy",
    "write_results",
]

#: Environments one process steps together; more only grows the batch past where it pays.
DEFAULT_BATCH = 32
#: CPU seconds a sandboxed chunk may spend per decision step it holds (a step costs ~0.4 ms).
CPU_SECONDS_PER_STEP_LIMIT = 0.005
#: Columns of the per-run table, in order.
RESULT_COLUMNS = (
    "index", "condition", "track_seed", "start_tile", "start_fraction", "lateral_offset",
    "heading_offset", "start_speed", "noise", "noise_seed", "eas", "tiles", "n_tiles",
    "progress", "time_s", "completed", "off_track_s", "steps",
)

Progress = Callable[[int], None]


@dataclass(frozen=True, slots=True)
class RunResult:
    """How one run went: its spec plus the episode metrics."""

    spec: RunSpec
    eas: float
    tiles: int
    n_tiles: int
    progress: float
    time_s: float
    completed: bool
    off_track_s: float
    steps: int

    @classmethod
    def from_metrics(cls, spec: RunSpec, metrics: dict[str, Any]) -> RunResult:
        return cls(
            spec=spec,
            eas=float(metrics["eas"]),
            tiles=int(metrics["tiles_covered"]),
            n_tiles=int(metrics["n_tiles"]),
            progress=float(metrics["progress"]),
            time_s=float(metrics["time_s"]),
            completed=bool(metrics["completed"]),
            off_track_s=float(metrics["off_track_s"]),
            steps=int(metrics["steps"]),
        )

    def metrics(self) -> dict[str, Any]:
        """The episode metrics `from_metrics` reads, back (what a sandbox child sends)."""
        return {"eas": self.eas, "progress": self.progress, "tiles_covered": self.tiles,
                "n_tiles": self.n_tiles, "time_s": self.time_s, "off_track_s": self.off_track_s,
                "completed": self.completed, "steps": self.steps, "ended_early": False}

    def row(self) -> dict[str, Any]:
        """One row of the per-run table (`RESULT_COLUMNS`)."""
        start = self.spec.start
        return {
            "index": self.spec.index,
            "condition": self.spec.condition,
            "track_seed": self.spec.track_seed,
            "start_tile": start.tile,
            "start_fraction": start.fraction,
            "lateral_offset": start.lateral_offset,
            "heading_offset": start.heading_offset,
            "start_speed": start.speed,
            "noise": self.spec.noise,
            "noise_seed": self.spec.noise_seed,
            "eas": self.eas,
            "tiles": self.tiles,
            "n_tiles": self.n_tiles,
            "progress": self.progress,
            "time_s": self.time_s,
            "completed": self.completed,
            "off_track_s": self.off_track_s,
            "steps": self.steps,
        }


def run_lockstep(
    policy: Callable[[np.ndarray, np.ndarray], np.ndarray],
    runs: Sequence[RunSpec],
    *,
    batch: int = DEFAULT_BATCH,
    progress: Progress | None = None,
) -> list[RunResult]:
    """Run every spec in this process, up to `batch` environments stepped together.

    Each step calls `policy` once on the observations of all live environments; an environment
    whose episode ended takes the next run from the queue. Results come back in `runs` order.

    Raises:
        ValueError: for a start a track cannot host.
        PolicyOutputError: if the policy returns a bad action batch.
    """
    from interpretrt.carracing.rollout import EpisodeSlot, check_actions

    queue = deque(enumerate(runs))
    slots = [EpisodeSlot() for _ in range(min(batch, len(queue)))]
    live: list[tuple[EpisodeSlot, int, RunSpec]] = []
    results: dict[int, RunResult] = {}
    idle = list(slots)
    try:
        while queue or live:
            while idle and queue:
                slot, (position, run) = idle.pop(), queue.popleft()
                slot.begin(run.track_seed, run.start, run.noise, run.noise_seed, run.max_steps)
                live.append((slot, position, run))
            tiles = np.stack([slot.observation["tiles"] for slot, _, _ in live])
            indicators = np.stack([slot.observation["indicators"] for slot, _, _ in live])
            actions = check_actions(policy(tiles, indicators), len(live))
            still: list[tuple[EpisodeSlot, int, RunSpec]] = []
            for (slot, position, run), action in zip(live, actions, strict=True):
                done, info = slot.step(action)
                if not done:
                    still.append((slot, position, run))
                    continue
                results[position] = RunResult.from_metrics(run, slot.episode_metrics(info))
                idle.append(slot)
                if progress is not None:
                    progress(1)
            live = still
    finally:
        for slot in slots:
            slot.close()
    return [results[i] for i in range(len(runs))]


def batch_teachers() -> tuple[str, ...]:
    """Teachers that are a plain BatchPolicy: the expert and its re-tuned profiles.

    Teachers with a memory of their own (a reaction delay, a shaky hand, a planned drift) or a
    stopping rule act on one episode at a time and are left out: a lockstep batch changes which
    episode sits in which row.
    """
    from interpretrt.carracing.teachers import TEACHERS, ExpertTeacher, Teacher

    return tuple(
        name for name, cls in TEACHERS.items()
        if isinstance(cls, type) and issubclass(cls, ExpertTeacher)
        and cls.act is ExpertTeacher.act and cls.reset is Teacher.reset
        and cls.wants_to_stop is Teacher.wants_to_stop
    )


def teacher_batch_policy(name: str) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """The BatchPolicy of a teacher by name; a picklable policy factory is
    `functools.partial(teacher_batch_policy, name)`.

    Raises:
        ValueError: for a name that is not in `batch_teachers()`.
    """
    import functools

    from interpretrt.carracing.teachers import TEACHERS, expert_policy

    if name not in batch_teachers():
        raise ValueError(
            f"unknown teacher {name!r}; choose one of {list(batch_teachers())} or give a policy "
            "artefact"
        )
    # attr-defined: TEACHERS is typed by what it builds; each value is a class with `params`
    return functools.partial(expert_policy, params=TEACHERS[name].params)  # type: ignore[attr-defined]  # see above


def _chunks(n_runs: int, count: int) -> list[list[int]]:
    """Split run positions into `count` interleaved chunks, so each gets a mix of conditions."""
    return [list(range(i, n_runs, count)) for i in range(min(count, n_runs))]


def _lockstep_from_factory(
    policy_factory: Callable[[], Any], runs: list[RunSpec], batch: int
) -> list[RunResult]:
    """Worker body: build the policy in this process, then run its chunk."""
    return run_lockstep(policy_factory(), runs, batch=batch)


def evaluate(
    policy_factory: Callable[[], Any],
    runs: Sequence[RunSpec],
    processes: int = 2,
    *,
    batch: int = DEFAULT_BATCH,
    progress: Progress | None = None,
    chunks_per_process: int = 8,
) -> list[RunResult]:
    """Run the specs across `processes` worker processes, each in lockstep.

    `policy_factory` is a picklable zero-argument callable (a top-level function or a
    `functools.partial` of one) that builds the BatchPolicy in each worker. Work goes out in
    `processes * chunks_per_process` chunks so that a worker finishing early takes another.
    With `processes=1` everything runs in this process.
    """
    runs = list(runs)
    if processes < 1:
        raise ValueError(f"processes must be at least 1, got {processes}")
    if processes == 1 or len(runs) <= 1:
        return run_lockstep(policy_factory(), runs, batch=batch, progress=progress)
    pieces = _chunks(len(runs), processes * chunks_per_process)
    # spawn, not fork: the caller may be a threaded server, and a forked copy of its threads'
    # locks can deadlock the child.
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=processes, mp_context=context) as pool:
        futures = {
            pool.submit(_lockstep_from_factory, policy_factory, [runs[i] for i in piece],
                        batch): piece
            for piece in pieces
        }
        return _gather(futures, len(runs), progress)


def _gather(
    futures: dict[Future[list[RunResult]], list[int]], n_runs: int, progress: Progress | None
) -> list[RunResult]:
    """Collect chunk results back into run order (each future's value is its chunk's results)."""
    results: list[RunResult | None] = [None] * n_runs
    for future in as_completed(futures):
        piece = futures[future]
        for position, result in zip(piece, future.result(), strict=True):
            results[position] = result
        if progress is not None:
            progress(len(piece))
    return [r for r in results if r is not None]


def evaluate_artifact(
    artifact: bytes,
    runs: Sequence[RunSpec],
    processes: int = 2,
    *,
    batch: int = DEFAULT_BATCH,
    progress: Progress | None = None,
    chunks_per_process: int = 2,
) -> list[RunResult]:
    """Like `evaluate`, for a policy artefact whose code must run only in a sandbox.

    Each chunk runs in its own `interpretrt.policy.sandbox.run_sandboxed` child, where the
    artefact is loaded; `processes` chunks run at once. The children send back one checked
    `EpisodeMetrics` per run; the results are built here from the specs this process holds.
    """
    from concurrent.futures import ThreadPoolExecutor

    from interpretrt.policy.drives import check_artifact

    check_artifact(artifact)
    runs = list(runs)
    pieces = _chunks(len(runs), max(1, processes) * chunks_per_process)
    # Threads only wait on the sandboxed children; the work is in the children.
    with ThreadPoolExecutor(max_workers=max(1, processes)) as pool:
        futures = {pool.submit(_sandboxed_chunk, artifact, [runs[i] for i in piece], batch): piece
                   for piece in pieces}
        return _gather(futures, len(runs), progress)


def _sandboxed_chunk(artifact: bytes, runs: list[RunSpec], batch: int) -> list[RunResult]:
    from interpretrt.policy.drives import EpisodeMetrics, drive_runs
    from interpretrt.policy.sandbox import run_sandboxed

    metrics = run_sandboxed(drive_runs, artifact, runs, batch, result=list[EpisodeMetrics],
                            limits=_chunk_limits(runs))
    if len(metrics) != len(runs):
        from interpretrt.policy.errors import SandboxProtocolError

        raise SandboxProtocolError("An evaluation chunk sent back the wrong number of runs.")
    return [RunResult.from_metrics(spec, m.model_dump()) for spec, m in zip(runs, metrics,
                                                                             strict=True)]


def _chunk_limits(runs: Sequence[RunSpec]) -> Any:
    """Sandbox limits that fit a chunk: the default CPU limit is sized for one call, not 100 runs.

    A 1000-step run costs well under half a CPU second; a chunk gets a generous multiple of that
    so that only a policy that is pathologically slow hits the limit.
    """
    from interpretrt.policy.sandbox import SandboxLimits

    defaults = SandboxLimits()
    steps = sum(run.max_steps for run in runs)
    cpu = max(defaults.cpu_seconds, 30.0 + steps * CPU_SECONDS_PER_STEP_LIMIT)
    return defaults.model_copy(update={"cpu_seconds": cpu,
                                       "wall_seconds": max(defaults.wall_seconds, 3 * cpu)})


def results_table(results: Iterable[RunResult]) -> list[dict[str, Any]]:
    """The per-run table: one dict per run with the `RESULT_COLUMNS`."""
    return [result.row() for result in results]


def summarise(results: Iterable[RunResult]) -> list[dict[str, Any]]:
    """Per condition (in `CONDITIONS` order, then any others): n, mean EAS, completion rate."""
    by_condition: dict[str, list[RunResult]] = {}
    for result in results:
        by_condition.setdefault(result.spec.condition, []).append(result)
    order = [c for c in CONDITIONS if c in by_condition]
    order += sorted(c for c in by_condition if c not in CONDITIONS)
    summary = []
    for condition in order:
        group = by_condition[condition]
        eas = np.array([r.eas for r in group], dtype=np.float64)
        summary.append({
            "condition": condition,
            "n": len(group),
            "mean_eas": float(eas.mean()),
            "std_eas": float(eas.std(ddof=1)) if len(group) > 1 else 0.0,
            "completion_rate": float(np.mean([r.completed for r in group])),
            "mean_off_track_s": float(np.mean([r.off_track_s for r in group])),
        })
    return summary


def write_results(results: Sequence[RunResult], path: Path | str) -> Path:
    """Write the per-run table as CSV or Parquet, chosen by the file's suffix."""
    path = Path(path)
    rows = results_table(results)
    if path.suffix == ".csv":
        with path.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(RESULT_COLUMNS))
            writer.writeheader()
            writer.writerows({k: _csv_value(v) for k, v in row.items()} for row in rows)
    elif path.suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        columns = {name: [row[name] for row in rows] for name in RESULT_COLUMNS}
        pq.write_table(pa.table(columns, schema=_parquet_schema(pa)), path)
    else:
        raise ValueError(f"cannot write {path.name!r}: give a file ending in .csv or .parquet")
    return path


def _csv_value(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, float) and not math.isfinite(value):
        return ""
    return value


def _parquet_schema(pa: Any) -> Any:
    types = {
        "index": pa.int32(), "condition": pa.string(), "track_seed": pa.int64(),
        "start_tile": pa.int32(), "start_fraction": pa.float64(), "lateral_offset": pa.float64(),
        "heading_offset": pa.float64(), "start_speed": pa.float64(), "noise": pa.string(),
        "noise_seed": pa.int32(), "eas": pa.float64(), "tiles": pa.int32(),
        "n_tiles": pa.int32(), "progress": pa.float64(), "time_s": pa.float64(),
        "completed": pa.bool_(), "off_track_s": pa.float64(), "steps": pa.int32(),
    }
    return pa.schema([(name, types[name]) for name in RESULT_COLUMNS])
