"""The workers' warm-up switch: a starting worker warms up for the queues it consumes from,
and for none when `INTERPRET_JOBS_WARM_UP_ON_START` is off."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from interpretrt.jobs import queues
from interpretrt.jobs.app import queues_to_warm
from interpretrt.jobs.settings import JobsSettings


def _worker(settings: JobsSettings, consumes: set[str]) -> object:
    """What Celery hands a `worker_ready` handler: a consumer whose app knows its queues."""
    amqp = SimpleNamespace(queues=SimpleNamespace(consume_from={name: None for name in consumes}))
    return SimpleNamespace(app=SimpleNamespace(conf={"interpret_settings": settings}, amqp=amqp))


def test_a_worker_warms_up_for_the_queues_it_consumes() -> None:
    worker = _worker(JobsSettings(), {queues.TRAIN, queues.EVALUATE})
    assert queues_to_warm(worker) == {queues.TRAIN, queues.EVALUATE}


def test_the_switch_turns_the_warm_up_off(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("INTERPRET_JOBS_WARM_UP_ON_START", "false")
    settings = JobsSettings()
    assert settings.warm_up_on_start is False
    assert queues_to_warm(_worker(settings, {queues.RESTRUCTURE})) == set()
