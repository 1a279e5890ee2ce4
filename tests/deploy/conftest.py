"""The running compose stack the tests of tests/deploy/test_compose_*.py talk to.

They need a Docker engine and a stack started from docker-compose.yml whose gateway is at
`INTERPRET_TEST_BASE_URL` (experimenter key in `INTERPRET_TEST_EXPERIMENTER_KEY`, compose project
in `INTERPRET_TEST_COMPOSE_PROJECT`): `make test-deploy` (deploy/compose-test.sh) builds and
starts one, engine included, and stops it after. Without one they skip and say so. Every test
that uses the engine is marked `compose`: `make test` runs the pytest suite without them and then
deploy/compose-test.sh with them, against the stack it starts.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from typing import Any

import httpx
import pytest

from tests.deploy.stack import answers
from tests.jobs.rest_client import Experimenter
from tests.support.services import wait_for


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    for item in items:
        if "docker_client" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.compose)


@pytest.fixture(scope="session")
def docker_client() -> Iterator[Any]:
    import docker
    from docker.errors import DockerException

    try:
        client = docker.from_env(timeout=30)
        client.ping()
    except DockerException as exc:
        pytest.skip(f"no Docker engine answers ({exc.__class__.__name__}): the compose "
                    "tests need a running stack (make test-deploy starts one)")
    yield client
    client.close()


@pytest.fixture(scope="session")
def experimenter(docker_client: Any) -> Experimenter:
    base_url = os.environ.get("INTERPRET_TEST_BASE_URL")
    if not base_url:
        pytest.skip("INTERPRET_TEST_BASE_URL is not set: name the compose stack's gateway "
                    "(make test-deploy does) to run the compose tests")
    base_url = base_url.rstrip("/")
    # `up -d` returns once the containers are created; the gateway may still be starting.
    wait_for(answers(lambda: httpx.get(f"{base_url}/health", timeout=5)), 180,
             f"the gateway at {base_url} to answer", interval_s=1)
    return Experimenter(base_url, os.environ.get("INTERPRET_TEST_EXPERIMENTER_KEY", ""))


@pytest.fixture(scope="session")
def compose_project() -> str:
    return os.environ.get("INTERPRET_TEST_COMPOSE_PROJECT", "")
