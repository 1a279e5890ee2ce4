"""Schemathesis against the gateway's own OpenAPI document, on a real store and gateway: every
operation gets generated requests that fit its schema and requests that break it, once with a
participant's token and once with the experimenter's key, and no answer may be a 5xx.

Bounded and repeatable: a fixed number of examples per operation and mode, derandomised (the
same requests every run, so CI does not find a new input by chance), no shrinking (a failing
request is reported as it was sent, with its curl command), a timeout on every request and one
on the whole test. The stack is this module's own, with Redis queues in a database of their own,
so the fuzzer's deletions and its train-and-test job touch nothing another test uses.
"""

from __future__ import annotations

import contextlib
import time
import uuid
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field

import httpx
import pytest
import redis
import requests
import schemathesis
from hypothesis import HealthCheck, Phase, given, settings
from hypothesis.errors import Unsatisfiable
from schemathesis import Case, GenerationMode

from interpretrt.jobs.queues import QUEUES
from tests.gateway.conftest import EXPERIMENTER_KEY, ParticipantFactory, System
from tests.gateway.payloads import valid_npz

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]

#: Generated requests per operation and generation mode (positive, negative).
MAX_EXAMPLES = 25
#: Seconds one request may take before it counts as a server failure.
REQUEST_TIMEOUT_S = 20.0
#: A Redis database no worker listens on: the fuzzer's train-and-test goes nowhere.
REDIS_URL = "redis://127.0.0.1:6379/13"


@dataclass
class FuzzReport:
    examples: int = 0
    operations: int = 0
    seconds: float = 0.0
    #: (operation, status, the start of the body, a curl command that repeats the request)
    server_errors: list[tuple[str, int, str, str]] = field(default_factory=list)
    #: Requests the HTTP client could not even send (a header it refuses to encode, ...).
    unsendable: int = 0
    #: Answers by class: how many 2xx, 4xx, 5xx.
    answers: Counter[str] = field(default_factory=Counter)

    def summary(self) -> str:
        answers = ", ".join(f"{count} {kind}" for kind, count in sorted(self.answers.items()))
        return (f"{self.examples} examples over {self.operations} operations in "
                f"{self.seconds:.1f} s ({answers}): {len(self.server_errors)} server errors, "
                f"{self.unsendable} unsendable")


@pytest.fixture(scope="module")
def fuzzed(tmp_path_factory: pytest.TempPathFactory) -> Iterator[System]:
    system = System(tmp_path_factory.mktemp("fuzz-openapi"))
    system.env["INTERPRET_JOBS_REDIS_URL"] = REDIS_URL
    with system.store(), system.gateway():
        yield system
    with redis.Redis.from_url(REDIS_URL) as queues:
        queues.delete(*QUEUES)  # a train-and-test the fuzzer queued, which no worker will take


@pytest.fixture(scope="module")
def credentials(fuzzed: System) -> Iterator[dict[str, dict[str, str]]]:
    """Headers per role; the participant has an instruction and a demonstration, so small ids
    lead somewhere real."""
    experimenter = {"Authorization": f"Bearer {EXPERIMENTER_KEY}"}
    admin = httpx.Client(base_url=fuzzed.gateway_url + "/api/v1", headers=experimenter,
                         timeout=30.0)
    study = admin.post("/studies", json={"name": f"fuzz-{uuid.uuid4().hex[:8]}"}).json()
    factory = ParticipantFactory(fuzzed, admin, study["id"])
    participant = factory("interpret")
    assert participant.post("/instructions", json={"text": "stay in the middle"}).is_success
    assert participant.post("/demonstrations", content=valid_npz(20),
                            headers={"Content-Type": "application/octet-stream"}).is_success
    yield {"participant": {"Authorization": f"Bearer {participant.token}"},  # type: ignore[attr-defined]
           "experimenter": experimenter}
    factory.close()
    admin.close()


def fuzz(schema: schemathesis.BaseSchema, base_url: str, headers: dict[str, str]) -> FuzzReport:
    report = FuzzReport()
    began = time.monotonic()
    with requests.Session() as session:
        for result in schema.get_all_operations():
            operation = result.ok()
            report.operations += 1
            for mode in (GenerationMode.POSITIVE, GenerationMode.NEGATIVE):
                _fuzz_operation(operation, mode, session, base_url, headers, report)
    report.seconds = time.monotonic() - began
    return report


def _fuzz_operation(operation: schemathesis.APIOperation, mode: GenerationMode,
                    session: requests.Session, base_url: str, headers: dict[str, str],
                    report: FuzzReport) -> None:
    @settings(max_examples=MAX_EXAMPLES, deadline=None, derandomize=True, database=None,
              phases=[Phase.explicit, Phase.generate], suppress_health_check=list(HealthCheck))
    @given(case=operation.as_strategy(generation_mode=mode))
    def run(case: Case) -> None:
        report.examples += 1
        try:
            response = case.call(base_url=base_url, session=session, headers=headers,
                                 timeout=REQUEST_TIMEOUT_S)
        except (requests.exceptions.InvalidHeader, requests.exceptions.InvalidURL,
                UnicodeEncodeError):
            report.unsendable += 1
            return
        except requests.exceptions.RequestException as error:  # no answer: the server failed
            report.server_errors.append((operation.label, 0, repr(error)[:200],
                                         case.as_curl_command(base_url=base_url)))
            return
        report.answers[f"{response.status_code // 100}xx"] += 1
        if response.status_code >= 500:
            report.server_errors.append((operation.label, response.status_code,
                                         response.text[:200],
                                         case.as_curl_command(base_url=base_url)))

    # An operation with nothing to break (no parameters, no body) has no negative case.
    with contextlib.suppress(Unsatisfiable):
        run()


@pytest.mark.parametrize("role", ["participant", "experimenter"])
def test_no_generated_request_gets_a_server_error(fuzzed: System,
                                                  credentials: dict[str, dict[str, str]],
                                                  role: str) -> None:
    schema = schemathesis.openapi.from_url(fuzzed.gateway_url + "/api/v1/openapi.json")
    report = fuzz(schema, fuzzed.gateway_url, credentials[role])
    print(f"schemathesis as the {role}: {report.summary()}")
    assert report.operations >= 30 and report.examples >= 20 * report.operations, report.summary()
    failures = "\n".join(f"{label} -> {status}: {body}\n    {curl}"
                         for label, status, body, curl in report.server_errors[:20])
    assert not report.server_errors, f"{report.summary()}\n{failures}"
