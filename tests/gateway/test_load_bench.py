"""The load bench runs against a real gateway, bounded, and refuses non-loopback addresses."""

from __future__ import annotations

import asyncio
import json

import pytest

from interpretrt.bench.load import LoadOptions, check_loopback, report_dict, run_load
from tests.gateway.conftest import EXPERIMENTER_KEY, System
from tests.gateway.processes import ServiceProcess


def test_refuses_addresses_off_loopback() -> None:
    with pytest.raises(SystemExit, match="loopback"):
        check_loopback("http://example.org:8000")
    check_loopback("http://127.0.0.1:8000")


def test_reads_are_measured_per_endpoint(system: System) -> None:
    options = LoadOptions(url=system.gateway_url, experimenter_key=EXPERIMENTER_KEY,
                          participants=4, read_rounds=2, think_s=0.0, wave=-1,
                          max_seconds=60)
    report = asyncio.run(run_load(system.gateway_url, options))
    assert report.failures == []
    assert len(report.latencies_ms["/me"]) == 4 * 2
    assert len(report.latencies_ms["/instructions"]) == 2 * 2  # interpret participants only
    assert len(report.latencies_ms["baseline /health"]) == 4 * 2
    assert all(value > 0 for values in report.latencies_ms.values() for value in values)
    figures = json.loads(json.dumps(report_dict(report, options)))
    assert figures["endpoints"]["/me"]["requests"] == 4 * 2
    assert set(figures["all_reads"]) == {"requests", "p50_ms", "p95_ms", "p95_over_baseline",
                                         "meets_goal"}
    assert figures["all_reads"]["requests"] == 4 * 2 * 3 + 2 * 2
    assert figures["endpoints"]["baseline /health"]["p95_over_baseline"] == 1.0


def test_jobs_are_timed_and_reads_go_on_while_the_wave_trains(
        system: System, workers: ServiceProcess, simulator: str) -> None:
    options = LoadOptions(url=system.gateway_url, experimenter_key=EXPERIMENTER_KEY,
                          participants=3, read_rounds=1, think_s=0.05, wave=2, max_seconds=240)
    report = asyncio.run(run_load(system.gateway_url, options))
    assert report.failures == []
    assert report.idle_start_s is not None and report.wave_jobs == 2
    assert len(report.wave_start_s) == 2
    busy = [v for key, values in report.busy_latencies_ms.items() if key != "baseline /health"
            for v in values]
    assert busy and all(value > 0 for value in busy)
    figures = json.loads(json.dumps(report_dict(report, options)))
    assert figures["reads_while_training"]["requests"] == len(busy)
    assert isinstance(figures["reads_while_training"]["meets_goal"], bool)
    assert figures["wave_jobs_per_min"] > 0
