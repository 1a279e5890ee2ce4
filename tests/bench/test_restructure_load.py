"""`interpret bench restructure-load`: a short run against the real processes it starts (Redis,
the store, a solo and then a threaded restructure worker, a slow loopback LLM), checked for each
restructure ending once and for the report's structure; never for a timing."""

from __future__ import annotations

import pytest

from interpretrt.bench.restructure_load import RestructureLoadOptions, report, run_restructure_load

pytestmark = pytest.mark.slow


def test_a_short_run_ends_every_restructure_once_and_reports_both_workers() -> None:
    options = RestructureLoadOptions(participants=3, llm_delay_s=0.5, concurrency=3)
    said: list[str] = []
    solo, threads = run_restructure_load(options, say=said.append)
    # the bench itself refuses a restructure that failed, took two attempts or asked twice
    for phase in (solo, threads):
        assert len(phase.waits_s) == 3 and all(wait > 0 for wait in phase.waits_s)
        assert phase.llm_calls == 3
    assert (solo.concurrency, threads.concurrency) == (1, 3)
    assert solo.llm_max_in_flight == 1  # one at a time, whatever the timing
    assert 1 <= threads.llm_max_in_flight <= 3
    lines = report([solo, threads], options)
    assert lines[2].startswith("solo (concurrency 1)")
    assert lines[3].startswith("threads (concurrency 3)")
    assert lines[-1].startswith("solo / threads: median wait x")
