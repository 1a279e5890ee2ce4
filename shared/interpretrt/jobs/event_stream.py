"""The job-progress event stream, one model for all: workers publish it, the gateway streams it,
clients read it.

A job's stream (`GET /jobs/{id}/events`, docs/api.md) is Server-Sent Events, each frame an event
name and one line of JSON:

- `snapshot`: a `JobView`, the job's row when the stream opened;
- `progress`: a `ProgressEvent`, as a worker published it on the job's Redis channel (or, when
  Redis does not answer, a change the gateway saw in the row, marked `"from": "store"`);
- `end`: a `JobView`, the final row (succeeded or failed); then the stream closes.

The publisher (`events.ProgressPublisher`) sends `ProgressEvent`s, the gateway frames them with
`sse_frame`, and every Python reader turns a frame back into a model with `parse_frame`, which
says what was wrong with a malformed one. `chain_steps()` is the chain table (`queues.STEPS`)
as a client places a `progress` event with it: which step a stage belongs to, and its share.
pydantic only: no torch, no Redis.
"""

from __future__ import annotations

import json
from datetime import datetime
from typing import Annotated, Any, Final, Literal

from pydantic import BaseModel, ConfigDict, Field, TypeAdapter, ValidationError

from interpretrt.jobs import queues
from interpretrt.store_api.schemas import JobState

SNAPSHOT: Final = "snapshot"
PROGRESS: Final = "progress"
END: Final = "end"
TERMINAL_STATES: Final = ("succeeded", "failed")


class JobView(BaseModel):
    """A job as its participant sees it; `stage_timings` holds seconds per finished stage."""

    id: str = Field(examples=["tt_5f0c2a9e41d84b7c"])
    kind: str = Field(examples=["train_and_test"])
    state: str = Field(examples=["running"], description="queued | running | succeeded | failed")
    stage: str | None = Field(None, examples=["train"])
    progress: float = Field(0.0, ge=0.0, le=1.0, examples=[0.4])
    message: str | None = Field(None, examples=["batch 320 of 800"])
    stage_timings: dict[str, float] = Field(default_factory=dict,
                                            examples=[{"restructure": 0.8, "train": 6.1}])
    error: str | None = None
    result: dict[str, Any] | None = None
    created_at: datetime | None = None
    started_at: datetime | None = None
    finished_at: datetime | None = None


class ProgressEvent(BaseModel):
    """One progress report of a job (for a chain: of its parent, whose bar the page shows)."""

    model_config = ConfigDict(extra="forbid", populate_by_name=True)

    job_id: str
    state: JobState
    stage: str | None = Field(None, description="the stage reporting (`queues.STEPS`)")
    fraction: float | None = Field(None, ge=0.0, le=1.0,
                                   description="the whole job's progress (the parent's bar)")
    stage_fraction: float | None = Field(None, ge=0.0, le=1.0,
                                         description="the progress within `stage`")
    message: str | None = None
    #: while training: the batch done, of how many, and its loss
    batch: int | None = None
    batches: int | None = None
    loss: float | None = None
    #: at the end: the job's result, or why it failed
    result: dict[str, Any] | None = None
    error: str | None = None
    source: Literal["worker", "store"] = Field(
        "worker", alias="from",
        description="`store`: read from the job's row while Redis did not answer")

    def to_json(self) -> str:
        """The event on the wire: one line of JSON, unset fields left out."""
        return self.model_dump_json(by_alias=True, exclude_none=True)


class StageShare(BaseModel):
    name: str = Field(examples=["rollout"])
    share: float = Field(ge=0.0, le=1.0, examples=[0.13],
                         description="the share of the whole job's bar this stage fills")


class StepView(BaseModel):
    """One step of a train-and-test chain and the stages it reports, in order."""

    name: str = Field(examples=["test"], description="the step (a key of `stage_timings`)")
    stages: list[StageShare]


def chain_steps() -> list[StepView]:
    """The chain's steps in plan order, from `queues.STEPS` (the only table of them)."""
    return [StepView(name=step.name,
                     stages=[StageShare(name=name, share=share) for name, share in step.stages])
            for step in queues.STEPS]


class SnapshotFrame(BaseModel):
    event: Literal["snapshot"]
    data: JobView


class ProgressFrame(BaseModel):
    event: Literal["progress"]
    data: ProgressEvent


class EndFrame(BaseModel):
    event: Literal["end"]
    data: JobView


#: A frame of the stream: its SSE event name and the JSON data of that event.
JobFrame = Annotated[SnapshotFrame | ProgressFrame | EndFrame, Field(discriminator="event")]
_FRAME: TypeAdapter[SnapshotFrame | ProgressFrame | EndFrame] = TypeAdapter(JobFrame)


class MalformedEvent(ValueError):
    """A frame of a job's event stream that is not one the stream sends."""


def parse_progress(body: str | bytes) -> ProgressEvent:
    """A published progress event from its JSON body.

    Raises:
        MalformedEvent: the body is not JSON, or not a progress event.
    """
    try:
        return ProgressEvent.model_validate_json(body)
    except ValidationError as error:
        raise MalformedEvent(f"a progress event is malformed: {_first(error)}") from None


def parse_frame(event: str, data: str) -> SnapshotFrame | ProgressFrame | EndFrame:
    """One frame of `GET /jobs/{id}/events` from its event name and data line.

    Raises:
        MalformedEvent: an unknown event name, data that is not JSON, or data that does not
            fit the event's model (the message names the event and the field).
    """
    if event not in (SNAPSHOT, PROGRESS, END):
        raise MalformedEvent(f"the job stream sent an unknown event `{event}`; it sends "
                             f"{SNAPSHOT}, {PROGRESS} and {END}")
    try:
        body = json.loads(data)
    except json.JSONDecodeError as error:
        raise MalformedEvent(f"the `{event}` event's data is not JSON: {error}") from None
    try:
        return _FRAME.validate_python({"event": event, "data": body})
    except ValidationError as error:
        raise MalformedEvent(f"the `{event}` event is malformed: {_first(error)}") from None


def frame_data(frame: SnapshotFrame | ProgressFrame | EndFrame) -> dict[str, Any]:
    """The frame's data as a dict of the fields it was sent with (for callers that read dicts)."""
    return frame.data.model_dump(mode="json", by_alias=True, exclude_unset=True)


def sse_frame(event: str, data: JobView | ProgressEvent, event_id: int | None = None) -> bytes:
    """One Server-Sent Event of the stream; `data` is one line of JSON."""
    lines = [] if event_id is None else [f"id: {event_id}"]
    lines.append(f"event: {event}")
    body = data.to_json() if isinstance(data, ProgressEvent) else data.model_dump_json()
    lines.append("data: " + body)
    return ("\n".join(lines) + "\n\n").encode()


def _first(error: ValidationError) -> str:
    """The first problem pydantic found, as `field: message`."""
    first = error.errors()[0]
    where = ".".join(str(part) for part in first["loc"]) or "the body"
    return f"{where}: {first['msg']}" + (
        f" ({len(error.errors()) - 1} more)" if len(error.errors()) > 1 else "")
