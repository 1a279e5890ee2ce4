"""`interpret bench load`: a short lab against a whole local system it starts (launcher, real
Redis, store, gateway, simulator, workers), checked for the report's structure and sanity and
for every job having ended exactly once; never for a timing."""

from __future__ import annotations

import asyncio
import json
import math

import pytest

from interpretrt.bench import load
from interpretrt.bench.load_cpu import role_of
from interpretrt.bench.load_lab import Pace
from interpretrt.bench.load_model import cores_for_wait, erlang_c, wait_quantile_s
from interpretrt.study_simulation.system import started_system


def test_refuses_addresses_off_loopback() -> None:
    with pytest.raises(SystemExit, match="loopback"):
        load.check_loopback("http://example.org:8000")
    load.check_loopback("http://127.0.0.1:8000")


def test_ranges_are_read_or_refused_with_the_form_to_use() -> None:
    assert load.parse_range("0.5-1", "--think") == (0.5, 1.0)
    assert load.parse_range("2", "--think") == (2.0, 2.0)
    for text in ("1-0.5", "a-b", "1-2-3", "-1"):
        with pytest.raises(ValueError, match="LOW-HIGH"):
            load.parse_range(text, "--think")


def test_roles_come_from_the_command_line() -> None:
    celery = ["/venv/bin/python", "-m", "celery", "-A", "interpretrt.jobs.app:celery_app",
              "worker", "-Q", "train", "-n", "train1@%h"]
    assert role_of(celery) == "worker:train"
    assert role_of(["/venv/bin/python", "-m", "interpretrt.gateway"]) == "gateway"
    assert role_of(["/usr/bin/redis-server", "--port", "0"]) == "redis"
    assert role_of(["/venv/bin/python", "-c", "from multiprocessing.forkserver import main"]) \
        is None  # a helper: counted with the process that started it


def test_the_queue_model_agrees_with_what_is_known_of_it() -> None:
    # One server: an arrival waits with the probability that the server is busy.
    assert erlang_c(1, 0.3) == pytest.approx(0.3)
    # Two servers at a = 1: C = 1/3 (textbook value).
    assert erlang_c(2, 1.0) == pytest.approx(1.0 / 3.0)
    assert wait_quantile_s(1, 1.0, 2.0) == math.inf  # arrivals faster than service
    light, heavy = cores_for_wait(0.05, 10.0, 30.0), cores_for_wait(0.5, 10.0, 30.0)
    assert light is not None and heavy is not None and 1 <= light < heavy
    assert heavy >= math.ceil(0.5 * 10.0)  # never fewer cores than the busy ones
    # A longer allowed wait never needs more cores.
    assert cores_for_wait(0.5, 10.0, 120.0) <= heavy  # type: ignore[operator]


@pytest.fixture(scope="module")
def lab_run(monkeypatch_module: pytest.MonkeyPatch) -> tuple[load.LoadRun, dict]:
    # A pace quick enough that a 25 s phase sees a few presses.
    monkeypatch_module.setitem(load.PACES, "quick", Pace("quick", (6.0, 10.0)))
    options = load.LoadOptions(participants=4, think_s=(0.2, 0.5), idle_s=3.0,
                               calibration_jobs=1, paces=("quick",), duration_s=25.0,
                               drain_s=240.0, workers_per_queue=1, compare_nice=5)
    env = {"INTERPRET_JOBS_TRAIN_BATCHES": "20", "INTERPRET_JOBS_ROLLOUT_MAX_STEPS": "200"}
    with started_system(1, print, env) as url:
        run = asyncio.run(load.run_load(url, options))
    figures = json.loads(json.dumps(load.report_dict(run, options)))
    return run, figures


@pytest.fixture(scope="module")
def monkeypatch_module():  # type: ignore[no-untyped-def]
    with pytest.MonkeyPatch.context() as patch:
        yield patch


def test_every_job_ended_exactly_once(lab_run: tuple[load.LoadRun, dict]) -> None:
    run, figures = lab_run
    assert run.recorder.failures == []
    once = figures["exactly_once"]
    assert once["problems"] == [] and once["ok"] is True
    # two warm-up jobs, one calibration job, and at least one press in each paced phase
    assert once["jobs"] >= 5
    assert once["jobs"] == len({record.job_id for record in run.recorder.jobs})
    assert all(detail["state"] == "succeeded" for detail in run.details.values())


def test_the_phases_report_reads_like_the_web_ui_makes_them(
        lab_run: tuple[load.LoadRun, dict]) -> None:
    _, figures = lab_run
    assert list(figures["phases"]) == ["idle", "warm-up", "calibration",
                                       "quick, workers nice 5", "quick"]
    idle = figures["phases"]["idle"]
    assert {"/me", "/protocol", "/demonstrations", "/history", "/instructions",
            "/instructions/status", "/demonstrations/{id}/npz"} <= set(idle["routes_ms"])
    assert "home" in idle["pages_ms"] and idle["health_ms"]["n"] > 0
    quick = figures["phases"]["quick"]
    # once trained, the strategy and replay pages and the trajectories are read too
    assert "/rollouts/{id}/trajectory" in quick["routes_ms"]
    for spread in (idle["all_ms"], quick["all_ms"], quick["health_ms"]):
        assert spread["n"] > 0
        assert 0 < spread["p50"] <= spread["p95"] <= spread["p99"] <= spread["max"]
    total = sum(route["n"] for route in quick["routes_ms"].values())
    assert quick["all_ms"]["n"] == total
    assert quick["resent_reads"] >= 0
    # a home page loaded again takes its demonstrations from the browser cache, and the test
    # drives' trajectories after a 304 (gateway.recording_cache)
    assert idle["cache_hits"] > 0 and quick["not_modified"] > 0
    demand = quick["read_demand"]
    assert demand["cpu_ms_per_read"] > 0 and demand["reads_per_page"] >= 2  # /me, /protocol
    assert demand["cores_if_pages_took_no_time"] > 0


def test_jobs_are_timed_from_their_rows(lab_run: tuple[load.LoadRun, dict]) -> None:
    run, figures = lab_run
    jobs = figures["phases"]["quick"]["jobs"]
    assert jobs["pressed"] >= 1 and jobs["succeeded"] == jobs["pressed"]
    assert jobs["queued_to_started_s"]["n"] == jobs["pressed"]
    assert jobs["queued_to_finished_s"]["n"] == jobs["pressed"]
    for detail in run.details.values():
        assert 0 <= detail["queued_to_started_s"] <= detail["queued_to_finished_s"]
    assert {"train", "test"} <= set(jobs["stage_s"])
    assert jobs["finished_in_window_per_min"] >= 0


def test_cpu_is_measured_per_role_and_the_workers_priority_compared(
        lab_run: tuple[load.LoadRun, dict]) -> None:
    _, figures = lab_run
    assert figures["cpu_measured"] is True
    calibration = figures["calibration"]
    assert calibration["job_cpu_s"] > 0 and calibration["job_wall_s"] > 0
    cpu = figures["phases"]["quick"]["cpu"]
    assert {"gateway", "store", "worker:train"} <= set(cpu["roles_cpu_s"])
    assert cpu["roles_cpu_s"]["gateway"] > 0
    assert cpu["nice"]["worker:train"] == 0 and cpu["nice"]["gateway"] == 0
    niced = figures["phases"]["quick, workers nice 5"]
    assert niced["cpu"]["nice"]["worker:train"] == 5 and niced["cpu"]["nice"]["gateway"] == 0
    assert niced["jobs"]["pressed"] >= 1 and niced["jobs"]["succeeded"] == niced["jobs"]["pressed"]
    needs = figures["phases"]["quick"]["lab_needs"]
    for need in needs.values():
        assert isinstance(need["cores"], int) and need["cores"] >= 1
        assert need["cores"] >= need["cores_for_jobs"] >= 1
        assert need["jobs_per_min"] == pytest.approx(4 / 8.0 * 60.0)
    # a longer wait allowed never needs more cores
    assert needs["wait_60s"]["cores"] <= needs["wait_10s"]["cores"]


def test_the_printed_report_names_every_phase_and_the_verdicts(
        lab_run: tuple[load.LoadRun, dict]) -> None:
    _, figures = lab_run
    text = "\n".join(load.report_lines(figures))
    for name in figures["phases"]:
        assert f"\n{name} (" in text
    assert "one train-and-test alone:" in text and "cores if no page waited" in text
    assert "quick: reads p95 < 100 ms " in text and "start p95 <= 30 s:" in text
    assert "every job ended exactly once: yes" in text
