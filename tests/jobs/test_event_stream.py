"""The job-progress event stream's one model: published through a real Redis channel, framed as
the gateway frames it, parsed back as every reader parses it, and malformed frames refused with
a message that names what was wrong."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import pytest
import redis

from interpretrt.jobs import event_stream as es
from interpretrt.jobs import queues
from interpretrt.jobs.events import ProgressPublisher, job_channel
from interpretrt.launcher import redis_server
from interpretrt.launcher.ports import free_port
from tests.support.services import Service, wait_for


@pytest.fixture(scope="module")
def redis_url(tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    tmp = Path(tmp_path_factory.mktemp("event-stream"))
    port = free_port()
    argv = redis_server.redis_server_argv(redis_server.find_redis_server(), port, tmp)
    url = f"redis://127.0.0.1:{port}/0"
    with Service("redis", argv, {}, tmp, port=port, health_path=""):
        wait_for(lambda: redis_server.redis_answers(url), 20, "redis-server")
        yield url


def _split(frame: bytes) -> tuple[str, str]:
    """The event name and data line of one encoded frame, as an SSE client reads them."""
    fields = dict(line.split(": ", 1) for line in frame.decode().strip().splitlines())
    return fields["event"], fields["data"]


def test_a_published_event_arrives_as_the_model_it_was(redis_url: str) -> None:
    subscriber = redis.Redis.from_url(redis_url)
    pubsub = subscriber.pubsub()
    pubsub.subscribe(job_channel("t:", "tt_1"))
    wait_for(lambda: pubsub.get_message(timeout=0.1) is not None, 5, "the subscription")
    publisher = ProgressPublisher.from_url(redis_url, "t:")
    sent = es.ProgressEvent(job_id="tt_1", state="running", stage="train", fraction=0.4,
                            stage_fraction=0.5, message="batch 3 of 6", batch=3, batches=6,
                            loss=0.25)
    publisher.publish(sent)
    message = None

    def received() -> bool:
        nonlocal message
        message = pubsub.get_message(ignore_subscribe_messages=True, timeout=0.1)
        return message is not None

    wait_for(received, 5, "the published event")
    assert message is not None
    assert es.parse_progress(message["data"]) == sent
    assert "result" not in json.loads(message["data"])  # unset fields stay off the wire
    publisher.close()
    pubsub.close()
    subscriber.close()


def test_every_frame_round_trips_through_its_encoding() -> None:
    view = es.JobView(id="tt_2", kind="train_and_test", state="succeeded", progress=1.0,
                      stage_timings={"train": 1.5}, result={"nominal_eas": 31.0})
    store_row = es.ProgressEvent(job_id="tt_2", state="running", stage="rollout",
                                 fraction=0.9, source="store")
    for name, data in ((es.SNAPSHOT, view), (es.PROGRESS, store_row), (es.END, view)):
        frame = es.parse_frame(*_split(es.sse_frame(name, data, event_id=3)))
        assert frame.event == name and frame.data == data
    row = es.frame_data(es.parse_frame(*_split(es.sse_frame(es.PROGRESS, store_row))))
    assert row["from"] == "store" and "loss" not in row  # the wire's names, only what was sent


@pytest.mark.parametrize(("event", "data", "says"), [
    ("progres", '{"job_id": "j", "state": "running"}', "unknown event `progres`"),
    ("progress", "{not json", "`progress` event's data is not JSON"),
    ("progress", '{"job_id": "j", "state": "paused"}', "data.state"),
    ("progress", '{"job_id": "j", "state": "running", "fraction": 1.5}', "data.fraction"),
    ("progress", '{"job_id": "j", "state": "running", "speed": 3}', "data.speed"),
    ("end", '{"id": "j", "state": "succeeded"}', "data.kind"),
])
def test_a_malformed_frame_is_refused_naming_what_is_wrong(event: str, data: str,
                                                           says: str) -> None:
    with pytest.raises(es.MalformedEvent) as refused:
        es.parse_frame(event, data)
    assert says in str(refused.value), str(refused.value)


def test_a_malformed_published_body_is_refused() -> None:
    with pytest.raises(es.MalformedEvent, match="progress event is malformed: state"):
        es.parse_progress(b'{"job_id": "j"}')


def test_the_steps_a_page_reads_are_the_chain_table() -> None:
    steps = es.chain_steps()
    assert [step.name for step in steps] == [step.name for step in queues.STEPS]
    assert {stage.name: stage.share for step in steps for stage in step.stages} \
        == queues.STAGE_WEIGHTS


def test_the_stream_route_documents_its_frames_by_model() -> None:
    from interpretrt.gateway.app import create_app

    spec = create_app().openapi()
    answer = spec["paths"]["/api/v1/jobs/{job_id}/events"]["get"]["responses"]["200"]
    assert list(answer["content"]) == ["text/event-stream"]
    schema = answer["content"]["text/event-stream"]["schema"]
    assert schema["discriminator"]["propertyName"] == "event"
    assert set(schema["discriminator"]["mapping"]) == {es.SNAPSHOT, es.PROGRESS, es.END}
    frames = spec["components"]["schemas"]
    assert frames["ProgressFrame"]["properties"]["data"] == {
        "$ref": "#/components/schemas/ProgressEvent"}
    assert frames["EndFrame"]["properties"]["data"] == {"$ref": "#/components/schemas/JobView"}
    assert "from" in frames["ProgressEvent"]["properties"]  # the wire's name, not `source`
    steps = spec["paths"]["/api/v1/train-and-test/steps"]["get"]["responses"]["200"]
    assert steps["content"]["application/json"]["schema"]["items"] == {
        "$ref": "#/components/schemas/StepView"}
