"""Flower in the running compose stack (tests/deploy/conftest.py names it; `make test-deploy`):
built from our image, it answers 401 without the run's credentials and 200 with them, and its
command line holds no password."""

from __future__ import annotations

import time
from typing import Any

import httpx
import pytest

from tests.deploy.compose_file import compose_test_override, environment
from tests.deploy.stack import answers, containers
from tests.jobs.rest_client import Experimenter
from tests.support.services import wait_for

pytestmark = pytest.mark.slow


def _flower_url() -> str:
    port = environment(compose_test_override()["services"]["flower"])["INTERPRET_FLOWER_PORT"]
    return f"http://127.0.0.1:{port}"


def _credentials(container: Any) -> tuple[str, str]:
    """The user and password compose gave the container (deploy/compose-test.sh made them)."""
    env = dict(item.partition("=")[::2] for item in container.attrs["Config"]["Env"])
    user, _, password = env["INTERPRET_FLOWER_BASIC_AUTH"].partition(":")
    assert user and password, "the flower container has no INTERPRET_FLOWER_BASIC_AUTH"
    return user, password


def _wait_until_up(url: str) -> None:
    wait_for(answers(lambda: httpx.get(f"{url}/healthcheck", timeout=5)), 120,
             f"Flower at {url} to answer", interval_s=1)


def test_flower_wants_the_credentials(docker_client: Any, experimenter: Experimenter,
                                      compose_project: str) -> None:
    [container] = containers(docker_client, compose_project, "flower")
    user, password = _credentials(container)
    url = _flower_url()
    _wait_until_up(url)
    for path in ("/", "/workers", "/api/workers"):
        assert httpx.get(url + path, timeout=10).status_code == 401, path
        wrong = httpx.get(url + path, auth=(user, password + "x"), timeout=10)
        assert wrong.status_code == 401, path
        right = httpx.get(url + path, auth=(user, password), timeout=30)
        assert right.status_code == 200, path
    # The workers of the stack answer it (same broker, same key prefix); a solo-pool worker
    # answers only between jobs, so it is asked again for a while.
    deadline = time.monotonic() + 90
    while not httpx.get(url + "/api/workers?refresh=1", auth=(user, password), timeout=30).json():
        assert time.monotonic() < deadline, "Flower sees no worker of the stack after 90 s"
        time.sleep(3)
    # Flower replaced our entry point (pid 1): the password is in no process's command line.
    top = container.top(ps_args="-o pid,args")
    assert all(password not in " ".join(process) for process in top["Processes"]), top
