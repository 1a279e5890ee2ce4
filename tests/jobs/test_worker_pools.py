"""Which pool each worker runs (issue #14): threads for the restructure queue, solo elsewhere."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from interpretrt.jobs import queues
from interpretrt.launcher.settings import LauncherSettings
from interpretrt.launcher.stack import worker_argv, worker_specs
from interpretrt.settings_check import unknown_variables

ROOT = Path(__file__).resolve().parents[2]


def _pool(argv: list[str]) -> list[str]:
    start = argv.index("--pool")
    return argv[start:start + (2 if argv[start + 1] == "solo" else 4)]


def test_concurrency_one_is_the_solo_pool_and_more_is_threads() -> None:
    assert _pool(worker_argv("train", "train1")) == ["--pool", "solo"]
    assert _pool(worker_argv("restructure", "r1", 16)) == ["--pool", "threads",
                                                          "--concurrency", "16"]
    with pytest.raises(ValueError, match="concurrency must be 1 or more, not 0"):
        worker_argv("restructure", "r1", 0)


def test_the_launcher_gives_only_the_restructure_workers_threads() -> None:
    settings = LauncherSettings(workers_per_queue=2, restructure_concurrency=8,
                                _env_file=None)  # type: ignore[call-arg]
    pools = {spec.name: _pool(spec.argv) for spec in worker_specs(settings, {})}
    assert pools == {
        **{f"worker-{queues.RESTRUCTURE}{n}": ["--pool", "threads", "--concurrency", "8"]
           for n in (1, 2)},
        **{f"worker-{queue}{n}": ["--pool", "solo"] for queue in (queues.TRAIN, queues.EVALUATE)
           for n in (1, 2)},
    }
    assert LauncherSettings(_env_file=None).restructure_concurrency == 16  # type: ignore[call-arg]


def test_the_images_start_their_worker_with_the_concurrency_setting() -> None:
    dockerfile = (ROOT / "deploy" / "Dockerfile").read_text()
    commands = dict(re.findall(r'--queue \\"\$\{INTERPRET_WORKER_QUEUE:-(\w+)\}\\".*'
                               r'--concurrency \\"\$\{INTERPRET_WORKER_CONCURRENCY:-(\d+)\}',
                               dockerfile))
    assert commands == {"restructure": "16", "train": "1"}
    assert "--pool solo" not in dockerfile  # the pool is `interpret worker`'s choice


def test_the_concurrency_variable_is_known() -> None:
    assert unknown_variables({"INTERPRET_WORKER_CONCURRENCY": "4"}) == []
