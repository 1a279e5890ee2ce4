"""How many cores a lab needs: train-and-tests as a queue in front of k cores (Erlang C).

The model, stated so it can be argued with: train-and-tests arrive at random (Poisson) at
`participants / mean interval`; each needs `job_cpu_s` CPU-seconds on one core (a job runs in one
worker, whose work is single-threaded) with exponentially spread service times; k cores run k
jobs at once, with at least k train workers. A job waits longer than `t` with probability
`C(k, a) * exp(-(k * mu - lambda) * t)`, where `a = lambda / mu` and `C` is Erlang's C formula.
The cores the reads need (gateway, store, simulator, Redis) are added: the measured CPU per
read at the rate the participants would read if no page made them wait.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def percentile(values: Sequence[float], q: float) -> float | None:
    if not len(values):
        return None
    return float(np.percentile(np.asarray(values, dtype=np.float64), q))


def erlang_c(servers: int, offered: float) -> float:
    """The probability that an arrival waits, with `servers` busy-able and `offered` = lambda/mu."""
    if offered >= servers:
        return 1.0
    # The sum in a numerically tame form: terms a^n / n! built one from the last.
    term, total = 1.0, 1.0
    for n in range(1, servers):
        term *= offered / n
        total += term
    last = term * offered / servers
    waiting = last * servers / (servers - offered)
    return waiting / (total + waiting)


def wait_quantile_s(servers: int, arrivals_per_s: float, service_s: float,
                    q: float = 0.95) -> float:
    """The `q` quantile of a job's wait for a core (inf when the cores cannot keep up)."""
    mu = 1.0 / service_s
    offered = arrivals_per_s / mu
    if offered >= servers:
        return math.inf
    waits = erlang_c(servers, offered)
    if waits <= 1.0 - q:
        return 0.0
    return math.log(waits / (1.0 - q)) / (servers * mu - arrivals_per_s)


def cores_for_wait(arrivals_per_s: float, service_s: float, wait_s: float,
                   q: float = 0.95, limit: int = 512) -> int | None:
    """The fewest cores for which the `q` quantile of the wait is at most `wait_s`."""
    if arrivals_per_s <= 0 or service_s <= 0:
        return 0
    for servers in range(1, limit + 1):
        if wait_quantile_s(servers, arrivals_per_s, service_s, q) <= wait_s:
            return servers
    return None


def lab_estimate(participants: int, interval_s: tuple[float, float], job_cpu_s: float,
                 job_wall_s: float, wait_s: float,
                 read_cores: float) -> dict[str, float | int | None]:
    """Cores and train workers for `participants` each asking for a train-and-test every
    `interval_s` (uniform), for a job-start p95 of at most `wait_s`."""
    rate = participants / (sum(interval_s) / 2.0)
    job_cores = cores_for_wait(rate, job_cpu_s, wait_s)
    # A worker is held for the job's wall time, which is longer than its CPU time when it waits
    # for the store, the simulator or a cold sandbox.
    workers = cores_for_wait(rate, job_wall_s, wait_s)
    total = None if job_cores is None else job_cores + math.ceil(read_cores)
    return {"jobs_per_min": round(rate * 60.0, 2), "job_cpu_s": round(job_cpu_s, 2),
            "busy_cores_for_jobs": round(rate * job_cpu_s, 2),
            "cores_for_jobs": job_cores, "cores_for_reads": round(read_cores, 2),
            "cores": total, "train_workers": workers, "wait_p95_s": wait_s}
