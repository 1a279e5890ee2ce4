"""The public API's request and response models, with the examples OpenAPI shows.

Requests forbid unknown fields (`extra="forbid"`): a misspelt field is a 422 naming it, never a
silently ignored value. Where the store's own models already say the right thing they are reused
(`interpretrt.store_api.schemas`), with examples added; the gateway's own views leave out what a
client has no business seeing (leases, worker names, token hashes).
"""

from __future__ import annotations

from datetime import datetime
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from interpretrt.carracing.start import MAX_TILE_INDEX
from interpretrt.gateway.instruction_status import InstructionStatus
from interpretrt.jobs.event_stream import JobView as JobView  # the stream's snapshot and end
from interpretrt.store_api import schemas as store
from interpretrt.store_api.schema_base import Prose

Condition = store.Condition


def _examples(*examples: dict[str, Any]) -> ConfigDict:
    return ConfigDict(extra="forbid", json_schema_extra={"examples": list(examples)})


class RequestModel(BaseModel):
    """Base of the gateway's own request bodies: unknown fields are refused."""

    model_config = ConfigDict(extra="forbid")


# --- experimenter ------------------------------------------------------------------------------

class StudyCreate(store.StudyCreate):
    model_config = _examples({"name": "pilot-2026-03", "description": "Pilot of the study",
                              "assignment": "blocked", "block_size": 4, "min_tests": 4})


class ParticipantCreate(store.ParticipantCreate):
    model_config = _examples({"label": "P07"}, {"label": "P08", "condition": "baseline"})


class DeletionBody(RequestModel):
    """Why an experimenter deletes a record for good (kept in the audit log)."""

    model_config = _examples({"reason": "the participant typed personal data into it"})
    reason: Prose = Field(min_length=1, max_length=2000)


class EvaluationRequest(RequestModel):
    """Run the evaluation suite on a participant's policy (their submitted or current one)."""

    model_config = _examples({"profile": "quick"}, {"profile": "paper", "policy_id": 3})
    profile: Literal["quick", "paper"] = Field(
        "paper", description="`paper`: the study's 518 rollouts; `quick`: a few per condition.")
    policy_id: int | None = Field(None, ge=1, le=store.MAX_ROW_ID,
                                  description="Defaults to the submitted policy, else the "
                                              "current one.")


# --- participant -------------------------------------------------------------------------------

class JoinRequest(store.JoinRequest):
    model_config = _examples({"join_code": "K7QX2MPA"})


class JoinResponse(BaseModel):
    token: str = Field(description="Bearer token for every participant route; shown once. "
                                   "Joining again issues a new one and the old one stops working.")
    participant_id: int = Field(examples=[7])
    condition: Condition = Field(examples=["interpret"])


class Me(BaseModel):
    participant_id: int = Field(examples=[7])
    study_id: int = Field(examples=[1])
    condition: Condition = Field(examples=["interpret"])
    label: str | None = Field(None, examples=["P07"])
    current_policy_id: int | None = Field(None, examples=[3])
    tested_count: int = Field(0, description="Tests (watched rollouts) so far.", examples=[2])
    min_tests: int = Field(4, description="Tests needed before a submission.", examples=[4])
    submitted_policy_id: int | None = None
    stage: str = Field("teaching", description="Where you stand in the study protocol.")


class InstructionCreate(RequestModel):
    model_config = _examples({"text": "slow down before sharp turns"},
                             {"text": "go faster", "used": False})
    text: str = Field(description="One short instruction in plain language.")
    used: bool = Field(True, description="Whether training uses it straight away.")


class InstructionEdit(RequestModel):
    model_config = _examples({"text": "slow down before the curves"})
    text: str = Field(description="The instruction's new wording (the event log keeps the old).")


class ItemMove(RequestModel):
    """Move an instruction or demonstration between 'used' and 'not used', or reorder it."""

    model_config = _examples({"used": False}, {"position": 0}, {"used": True, "position": 2})
    used: bool | None = Field(None, description="True: used for training; false: not used.")
    position: int | None = Field(None, ge=0, le=10_000,
                                 description="New index in the list (0 = first); instructions "
                                             "only.")


class StartBody(RequestModel):
    """Where a rollout starts (the fields of `interpretrt.carracing.start.StartConfig`)."""

    model_config = _examples({"tile": 40, "lateral_offset": 0.05, "heading_offset": 0.0,
                              "speed": 0.0})
    tile: int | None = Field(None, ge=0, le=MAX_TILE_INDEX)
    fraction: float | None = Field(None, ge=0.0, lt=1.0)
    lateral_offset: float = Field(0.0, ge=-0.4, le=0.4)
    heading_offset: float = Field(0.0, ge=-3.141592653589793, le=3.141592653589793)
    speed: float = Field(40.0, ge=0.0, le=150.0)


class RolloutRequest(RequestModel):
    model_config = _examples({"start": {"tile": 40, "speed": 0.0}}, {})
    start: StartBody = Field(default_factory=StartBody)
    policy_id: int | None = Field(None, ge=1, le=store.MAX_ROW_ID,
                                  description="Defaults to the current policy.")
    max_steps: int = Field(1000, ge=1, le=1000,
                           description="Steps before the drive is cut off (the metric's 1000).")


class RolloutView(BaseModel):
    id: int = Field(examples=[17])
    policy_id: int = Field(examples=[3])
    track_seed: int = Field(examples=[0])
    start: dict[str, Any]
    eas: float | None = Field(None, examples=[47.9])
    metrics: dict[str, Any]
    tested_count: int = Field(description="The participant's tests so far.", examples=[3])
    trajectory: dict[str, Any] | None = Field(
        None, description="Per-step data of the drive for a replay, as the simulator returns it.")


class TrainAndTestRequest(RequestModel):
    model_config = _examples({})


class StrategyPoint(BaseModel):
    """One part of the strategy in plain words, with its technical form and its origin."""

    text: str = Field(examples=["It steers back towards the middle of the road when it drifts "
                                "to one side."])
    technical: str = ""
    instructions: list[str] = Field(default_factory=list, description="The instructions that "
                                    "asked for this part.")
    origin: Literal["instruction", "added", "default"] = Field(
        "default", description="instruction: asked for; added: so the car can drive; default: "
        "part of every structure")
    warnings: list[str] = Field(default_factory=list, description="In plain words: a learned "
                                "value that faded to about nothing or turned against its intent.")
    part: str = Field("", examples=["centre_line"], description="The part of the offline "
                      "concept library this point describes (\"\" when unknown): the strategy "
                      "diagram groups its boxes by it.")


class Strategy(BaseModel):
    policy_id: int | None = Field(examples=[3])
    summary: str = Field(examples=["The agent aims for a target speed of 45 ..."])
    instructions: list[str] = Field(default_factory=list, examples=[["stay in the middle"]])
    warnings: list[str] = Field(default_factory=list, description="Learned weights that push "
                                "the other way than the structure meant, and similar notes.")
    points: list[StrategyPoint] = Field(default_factory=list, description="The strategy in "
                                        "plain language, part by part.")
    general_warnings: list[str] = Field(default_factory=list, description="Plain-language notes "
                                        "not tied to one part.")
    unusable_instructions: list[InstructionStatus] = Field(
        default_factory=list, description="Instructions the agent could not use, with the "
        "reason and a hint.")


class SubmitRequest(RequestModel):
    model_config = _examples({}, {"history_entry_id": 12}, {"policy_id": 3})
    history_entry_id: int | None = Field(None, ge=1, le=store.MAX_ROW_ID,
                                         description="The trial (history entry) to submit; "
                                         "defaults to the newest.")
    policy_id: int | None = Field(None, ge=1, le=store.MAX_ROW_ID,
                                  description="Or name the trial by its policy.")


class SubmitResponse(BaseModel):
    participant_id: int
    policy_id: int
    tested_count: int
    submitted_at: datetime | None = None
    #: 1-based position of the submitted trial in the history, and its score.
    trial: int | None = None
    nominal_eas: float | None = None
    #: "Trial 3, average speed 47.2".
    label: str = ""
    #: The evaluation that decides the bonus (studies with a protocol).
    evaluation_job_id: str | None = None
    #: Where the participant stands now (`questionnaire`, or `done` without a protocol).
    stage: str = "done"


class Health(BaseModel):
    status: Literal["ok"] = "ok"
    service: str = "gateway"
    version: str = "0.1.0"
