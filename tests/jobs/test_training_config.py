"""The train stage's behaviour-cloning configuration: the job's batches, the worker's switches."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from interpretrt.jobs.settings import JobsSettings
from interpretrt.trainer.training_stage import _config


def _run(payload: dict, **settings: object) -> SimpleNamespace:
    return SimpleNamespace(payload=payload, context=SimpleNamespace(
        settings=JobsSettings(**settings)))  # type: ignore[arg-type]


def test_the_paper_recipe_on_the_compiled_step_by_default() -> None:
    config = _config(_run({}))
    assert config.n_batches == 800 and config.compiled_step is True


def test_the_job_sets_the_batches_and_the_worker_can_switch_compiling_off(
        monkeypatch: pytest.MonkeyPatch) -> None:
    assert _config(_run({"n_batches": 20})).n_batches == 20
    assert _config(_run({"n_batches": 20}, compiled_step=False)).compiled_step is False
    monkeypatch.setenv("INTERPRET_JOBS_COMPILED_STEP", "false")
    assert JobsSettings().compiled_step is False  # the variable docs/configuration.md names
