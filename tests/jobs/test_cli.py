"""The system commands' argument handling and `interpret reconcile` against the real store."""

from __future__ import annotations

import re
import time

import pytest
from typer.testing import CliRunner

from interpretrt.cli.main import app
from interpretrt.jobs import chain, dispatch
from interpretrt.jobs.broker_inspection import jobs_in_broker
from interpretrt.jobs.context import JobContext
from tests.jobs.participants import enrol
from tests.jobs.system_under_test import System


def test_worker_refuses_an_unknown_queue_and_names_the_right_ones() -> None:
    result = CliRunner().invoke(app, ["worker", "--queue", "training"])
    assert result.exit_code != 0
    text = " ".join(re.sub(r"[│╭╮╰╯─]", " ", result.output).split())  # unwrap the error box
    assert "'training' is not one of 'restructure', 'train', 'evaluate'" in text


def test_reconcile_sends_a_lost_job_again(system: System, context: JobContext,
                                          monkeypatch: pytest.MonkeyPatch) -> None:
    for name, value in system.env.items():
        monkeypatch.setenv(name, value)
    monkeypatch.setenv("INTERPRET_JOBS_QUEUED_GRACE_S", "0.1")
    study = context.store.create_study("cli")
    participant = enrol(context, study.id, "baseline", 7)
    parent = dispatch.submit_train_and_test(context, participant.id)
    context.redis.flushdb()
    time.sleep(0.3)  # the reconciler leaves jobs queued for less than the grace period alone
    result = CliRunner().invoke(app, ["reconcile"])
    assert result.exit_code == 0, result.output
    child_id = chain.child_id(parent.id, "train")
    assert f"{parent.id}: re-sent {child_id}" in result.output
    assert child_id in jobs_in_broker(context.redis, context.settings.key_prefix)
