"""The pydantic models of the store's API, shared by the server and the clients.

Inputs (`...Create`, `...Update`, requests) forbid unknown fields, so a misspelt field is a 422
that names it rather than a silently ignored value. Outputs ignore unknown fields, so an older
client keeps working against a newer store. Large arrays never appear here: demonstrations travel
as npz bytes and weights as safetensors bytes, in multipart bodies next to these models.
"""

from __future__ import annotations

import math
from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import (
    BeforeValidator,
    Field,
    field_validator,
)

from interpretrt.input_rules import check_plain_text, scrub_text
from interpretrt.store_api.protocol_schemas import ProtocolSettings
from interpretrt.store_api.schema_base import MAX_TEXT_CHARS, Input, Line, Output, Prose

Condition = Literal["interpret", "baseline"]
CONDITIONS: tuple[Condition, ...] = ("interpret", "baseline")
AssignmentScheme = Literal["alternate", "blocked"]
AgentKind = Literal["structured", "mlp"]
PolicyKind = Literal["structured", "mlp", "feature_mlp"]
JobKind = Literal["restructure", "train", "rollout", "evaluate", "train_and_test"]
JobState = Literal["queued", "running", "succeeded", "failed"]
RolloutPurpose = Literal["train_and_test", "test", "evaluation"]
#: Rollouts of these purposes are ones the participant watched: they count as "tested".
TESTED_PURPOSES: tuple[RolloutPurpose, ...] = ("train_and_test", "test")

#: Longest instruction text, in characters (the study's instructions were one short sentence).
MAX_INSTRUCTION_CHARS = 500
#: Longest code or section text of a structure, in characters.
MAX_SECTION_CHARS = 100_000
#: Largest row id: ids are 32-bit INTEGER columns on PostgreSQL (SQLite's hold 64 bits).
MAX_ROW_ID = 2**31 - 1
#: Largest track seed (the simulator's range).
MAX_TRACK_SEED = 2**31 - 1
#: What a job id may hold (the Celery task id, so also the idempotency key of a create).
JOB_ID_PATTERN = r"^[A-Za-z0-9_-]+$"
MAX_JOB_ID_CHARS = 64
#: Most items one page of a list holds (`?limit=`); a list asked for without a limit is whole.
MAX_PAGE_ITEMS = 1000

#: A row id: what the id columns can hold, so a larger number is a 422, never a database error.
RowId = Annotated[int, Field(ge=1, le=MAX_ROW_ID)]
TrackSeed = Annotated[int, Field(ge=0, le=MAX_TRACK_SEED)]
#: A reference to a job by id (parent ids, the job that produced a record).
JobRef = Annotated[str, Field(min_length=1, max_length=MAX_JOB_ID_CHARS, pattern=JOB_ID_PATTERN)]
#: A worker's diagnostic (a job's error, a progress message): whatever an exception's text held
#: is stored, with the characters a database cannot hold replaced by U+FFFD, never refused (a
#: worker that cannot record its failure leaves the job running until its lease ends).
Diagnostic = Annotated[str, BeforeValidator(
    lambda value: scrub_text(value) if isinstance(value, str) else value)]


def _finite(value: float | None, name: str) -> float | None:
    if value is not None and not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return value


# --- health ---------------------------------------------------------------------------------


class Health(Output):
    status: Literal["ok"]
    database: str
    revision: str | None


# --- studies --------------------------------------------------------------------------------


class StudyCreate(Input):
    name: Line = Field(min_length=1, max_length=200)
    description: Prose = Field("", max_length=MAX_TEXT_CHARS)
    #: `alternate`: interpret, baseline, interpret, ... ; `blocked`: a random order inside each
    #: block of `block_size` participants, half of each condition.
    assignment: AssignmentScheme = "blocked"
    block_size: int = Field(4, ge=2, le=64)
    #: Tests (watched rollouts) a participant needs before a submission is accepted.
    min_tests: int = Field(4, ge=0, le=1000)
    #: Seed of the blocked randomisation; drawn at random when left out.
    seed: int | None = Field(None, ge=0, le=2**31 - 1)
    #: The study protocol (consent, surveys, practice, bonus, debrief; `{}` is the paper's).
    #: Left out: a teaching-only study, where participants start teaching as soon as they join.
    protocol: ProtocolSettings | None = None

    @field_validator("name")
    @classmethod
    def _strip_name(cls, value: str) -> str:
        value = value.strip()
        if not value:
            raise ValueError("name must not be blank")
        return value

    @field_validator("block_size")
    @classmethod
    def _even_block(cls, value: int) -> int:
        if value % 2:
            raise ValueError(f"block_size must be even so each block is balanced, got {value}")
        return value


class Study(Output):
    id: int
    name: str
    description: str
    assignment: AssignmentScheme
    block_size: int
    min_tests: int
    seed: int
    enrolled: int
    participants_per_condition: dict[str, int] = Field(default_factory=dict)
    protocol: ProtocolSettings | None = None
    created_at: datetime


# --- participants and agents ----------------------------------------------------------------


class ParticipantCreate(Input):
    label: Line | None = Field(None, max_length=100)
    #: Set only to override the balanced assignment (an override takes no assignment slot).
    condition: Condition | None = None


class Participant(Output):
    id: int
    study_id: int
    label: str | None
    join_code: str
    condition: Condition
    enrolment_index: int | None
    agent_id: int
    tested_count: int
    submitted_policy_id: int | None
    submitted_at: datetime | None
    joined_at: datetime | None
    #: Where the participant stands in the study protocol (`protocol_schemas.STAGES`).
    stage: str = "teaching"
    withdrawn_at: datetime | None = None
    created_at: datetime


class ParticipantStatus(Participant):
    """A participant and where they stand, in one read: what the gateway's `/me` shows."""

    #: The agent's newest trained policy, if any.
    current_policy_id: int | None
    #: Tests the study asks for before a submission.
    min_tests: int


class JoinRequest(Input):
    join_code: Line = Field(min_length=1, max_length=64)


#: Longest participant token the store checks (the tokens it issues are 43 characters).
MAX_TOKEN_CHARS = 256


class TokenCheck(Input):
    token: Line = Field(min_length=1, max_length=MAX_TOKEN_CHARS)


class ParticipantCredentials(Output):
    """What a join returns: the participant and its token (shown once; the store keeps a hash)."""

    participant: Participant
    token: str


class StructureRecord(Input):
    """A policy structure as the restructurer produced it (see `interpretrt.policy.structure`)."""

    variables: Prose = Field("", max_length=MAX_SECTION_CHARS)
    description: Prose = Field("", max_length=MAX_SECTION_CHARS)
    connections: Prose = Field("", max_length=MAX_SECTION_CHARS)
    code: Prose = Field(min_length=1, max_length=MAX_SECTION_CHARS)
    provider: Line = Field("", max_length=200)
    model: Line = Field("", max_length=200)
    instructions: list[Prose] = Field(default_factory=list, max_length=1000)
    unmapped: list[Prose] = Field(default_factory=list, max_length=1000)
    notes: list[Prose] = Field(default_factory=list, max_length=1000)


class AgentStructureSet(Input):
    structure: StructureRecord
    #: The restructure job that produced it, if any.
    job_id: JobRef | None = None


class Agent(Output):
    id: int
    participant_id: int
    kind: AgentKind
    structure: dict[str, Any] | None
    structure_version: int
    structure_job_id: str | None
    current_policy_id: int | None
    updated_at: datetime


# --- instructions ---------------------------------------------------------------------------


class InstructionCreate(Input):
    text: str = Field(max_length=10 * MAX_INSTRUCTION_CHARS)
    used: bool = True

    @field_validator("text")
    @classmethod
    def _check_text(cls, value: str) -> str:
        check_plain_text(value, multiline=True)  # tabs and newlines fold into spaces below
        value = " ".join(value.split())
        if not value:
            raise ValueError("text is empty: send one short driving instruction")
        if len(value) > MAX_INSTRUCTION_CHARS:
            raise ValueError(
                f"text is {len(value)} characters long; keep an instruction under "
                f"{MAX_INSTRUCTION_CHARS} characters (one short sentence)"
            )
        return value


class UsedUpdate(Input):
    used: bool


class InstructionOrder(Input):
    #: Every instruction id of the participant, in the new order.
    ids: list[RowId] = Field(max_length=10_000)


class InstructionRef(Input):
    """An instruction as a policy remembers it: id and the text at training time."""

    id: RowId
    text: Prose = Field(max_length=MAX_INSTRUCTION_CHARS)


class Instruction(Output):
    id: int
    participant_id: int
    text: str
    position: int
    used: bool
    created_at: datetime
    updated_at: datetime


# --- demonstrations -------------------------------------------------------------------------


#: A drive key: the simulator's recording ids are 32 hex digits; any short token is accepted.
DRIVE_KEY_PATTERN = r"^[A-Za-z0-9_-]{1,64}$"


class DemonstrationFlags(Input):
    """How a stored drive starts out: used or not, cut off or not, and why, in words."""

    used: bool = True
    interrupted: bool = False
    note: Prose = Field("", max_length=MAX_TEXT_CHARS)
    #: The live drive's recording id (the simulator's): one demonstration per key.
    drive_key: str | None = Field(None, pattern=DRIVE_KEY_PATTERN)


class Demonstration(Output):
    """A demonstration's metadata; its arrays are at `/demonstrations/{id}/npz`."""

    id: int
    participant_id: int
    track_seed: int
    start: dict[str, Any]
    length: int
    source: str
    metrics: dict[str, Any] | None
    used: bool
    discarded: bool = False
    interrupted: bool = False
    note: str = ""
    has_thumbnail: bool
    npz_bytes: int
    sha256: str
    created_at: datetime
    updated_at: datetime


# --- policies -------------------------------------------------------------------------------


class PolicyCreate(Input):
    """A trained policy's metadata; its safetensors weights travel next to it."""

    kind: PolicyKind
    job_id: JobRef | None = None
    #: The claim's attempt (`Job.attempts` as the claim returned it). With `job_id`, the write
    #: is refused (409 `claim_lost`) unless that attempt still holds the running job.
    attempt: int | None = Field(None, ge=1, le=MAX_ROW_ID)
    #: The instructions used for this train-and-test, as the worker read them.
    instructions: list[InstructionRef] = Field(default_factory=list, max_length=10_000)
    demonstration_ids: list[RowId] = Field(default_factory=list, max_length=100_000)
    variables: Prose = Field("", max_length=MAX_SECTION_CHARS)
    description: Prose = Field("", max_length=MAX_SECTION_CHARS)
    connections: Prose = Field("", max_length=MAX_SECTION_CHARS)
    code: Prose = Field("", max_length=MAX_SECTION_CHARS)
    summary: Prose = Field("", max_length=MAX_SECTION_CHARS)
    loss_curve: list[float] = Field(default_factory=list, max_length=100_000)
    nominal_eas: float | None = None

    @field_validator("loss_curve")
    @classmethod
    def _finite_losses(cls, values: list[float]) -> list[float]:
        for index, value in enumerate(values):
            if not math.isfinite(value):
                raise ValueError(f"loss_curve[{index}] is {value!r}; every loss must be finite")
        return values

    @field_validator("nominal_eas")
    @classmethod
    def _finite_eas(cls, value: float | None) -> float | None:
        return _finite(value, "nominal_eas")


class PolicyUpdate(Input):
    nominal_eas: float | None = None
    summary: Prose | None = Field(None, max_length=MAX_SECTION_CHARS)
    #: The claim of the job making the change (a test stage): refused once it is void.
    job_id: JobRef | None = None
    attempt: int | None = Field(None, ge=1, le=MAX_ROW_ID)

    @field_validator("nominal_eas")
    @classmethod
    def _finite_eas(cls, value: float | None) -> float | None:
        return _finite(value, "nominal_eas")


class Policy(Output):
    """A policy's metadata; its weights are at `/policies/{id}/weights`."""

    id: int
    participant_id: int
    job_id: str | None
    kind: PolicyKind
    instructions: list[dict[str, Any]]
    demonstration_ids: list[int]
    variables: str
    description: str
    connections: str
    code: str
    summary: str
    loss_curve: list[float]
    nominal_eas: float | None
    weights_bytes: int
    created_at: datetime


# --- rollouts, evaluations, history ---------------------------------------------------------


class RolloutCreate(Input):
    purpose: RolloutPurpose
    job_id: JobRef | None = None
    #: The claim's attempt (`Job.attempts` as the claim returned it). With `job_id`, the write
    #: is refused (409 `claim_lost`) unless that attempt still holds the running job.
    attempt: int | None = Field(None, ge=1, le=MAX_ROW_ID)
    track_seed: TrackSeed
    start: dict[str, Any] = Field(default_factory=dict)
    #: The episode metrics (`info["metrics"]`): eas, progress, steps, completed, ...
    metrics: dict[str, Any] = Field(default_factory=dict)
    eas: float | None = None

    @field_validator("eas")
    @classmethod
    def _finite_eas(cls, value: float | None) -> float | None:
        return _finite(value, "eas")


class Rollout(Output):
    id: int
    policy_id: int
    participant_id: int
    job_id: str | None
    purpose: RolloutPurpose
    track_seed: int
    start: dict[str, Any]
    metrics: dict[str, Any]
    eas: float | None
    has_trajectory: bool
    has_thumbnail: bool
    created_at: datetime


class EvaluationCreate(Input):
    job_id: JobRef | None = None
    suite: Line = Field(min_length=1, max_length=200)
    #: Aggregates per evaluation condition, e.g. `{"unseen_tracks": {"mean_eas": 31.2}}`.
    summary: dict[str, Any] = Field(default_factory=dict)
    #: One row per rollout: condition, track_seed, start, eas, ...
    results: list[dict[str, Any]] = Field(default_factory=list, max_length=100_000)


class Evaluation(Output):
    id: int
    policy_id: int
    job_id: str | None
    suite: str
    summary: dict[str, Any]
    results: list[dict[str, Any]]
    created_at: datetime


class HistoryCreate(Input):
    policy_id: RowId
    nominal_eas: float | None = None
    #: The nominal rollout whose thumbnail and trajectory illustrate the entry.
    rollout_id: RowId | None = None
    #: The test job adding the entry.
    job_id: JobRef | None = None
    #: The claim's attempt (`Job.attempts` as the claim returned it). With `job_id`, the write
    #: is refused (409 `claim_lost`) unless that attempt still holds the running job.
    attempt: int | None = Field(None, ge=1, le=MAX_ROW_ID)

    @field_validator("nominal_eas")
    @classmethod
    def _finite_eas(cls, value: float | None) -> float | None:
        return _finite(value, "nominal_eas")


class HistoryEntry(Output):
    id: int
    participant_id: int
    policy_id: int
    nominal_eas: float | None
    rollout_id: int | None
    job_id: str | None
    created_at: datetime


# --- jobs -----------------------------------------------------------------------------------


class JobCreate(Input):
    kind: JobKind
    #: Optional client-chosen id (the Celery task id and idempotency key): creating a job with an
    #: id that exists returns the existing job if kind and participant match, 409 otherwise.
    id: str | None = Field(None, min_length=8, max_length=MAX_JOB_ID_CHARS,
                           pattern=JOB_ID_PATTERN)
    participant_id: RowId | None = None
    parent_id: JobRef | None = None
    payload: dict[str, Any] = Field(default_factory=dict)
    #: Seconds a claim holds the job; a running job whose lease ran out may be claimed again.
    lease_seconds: float = Field(300.0, gt=0, le=86_400)
    max_attempts: int = Field(3, ge=1, le=100)


class JobClaim(Input):
    worker: Line = Field(min_length=1, max_length=200)


class JobProgress(Input):
    fraction: float = Field(ge=0.0, le=1.0)
    stage: Line | None = Field(None, min_length=1, max_length=100)
    message: Diagnostic | None = Field(None, max_length=MAX_TEXT_CHARS)
    #: The attempt reporting (from the claim); a report from an older attempt is refused.
    attempt: int | None = Field(None, ge=1, le=MAX_ROW_ID)


class JobComplete(Input):
    result: dict[str, Any] = Field(default_factory=dict)
    #: Stage durations the worker measured itself, in seconds (merged over the store's own).
    timings: dict[str, float] = Field(default_factory=dict)

    @field_validator("timings")
    @classmethod
    def _finite_timings(cls, values: dict[str, float]) -> dict[str, float]:
        for name, value in values.items():
            if not math.isfinite(value) or value < 0:
                raise ValueError(f"timings[{name!r}] is {value!r}; send seconds >= 0")
        return values


class JobFail(Input):
    error: Diagnostic = Field(min_length=1, max_length=MAX_TEXT_CHARS)
    #: A retryable failure goes back to `queued` while attempts remain; otherwise `failed`.
    retryable: bool = False
    attempt: int | None = Field(None, ge=1, le=MAX_ROW_ID)


class Job(Output):
    id: str
    kind: JobKind
    state: JobState
    participant_id: int | None
    parent_id: str | None
    payload: dict[str, Any]
    result: dict[str, Any] | None
    error: str | None
    retryable: bool
    progress: float
    stage: str | None
    message: str | None
    stage_timings: dict[str, float]
    attempts: int
    max_attempts: int
    lease_seconds: float
    worker: str | None
    deadline: datetime | None
    resends: int
    created_at: datetime
    queued_at: datetime
    started_at: datetime | None
    finished_at: datetime | None


class ReconcileListing(Output):
    """What the reconciler must send again."""

    running_past_deadline: list[Job]
    queued_too_long: list[Job]


# --- audit ----------------------------------------------------------------------------------


class DeletionRequest(Input):
    #: Who deletes (the experimenter's name or id, as the gateway knows it).
    actor: Line = Field(min_length=1, max_length=200)
    reason: Prose = Field("", max_length=MAX_TEXT_CHARS)


class AuditEntry(Output):
    id: int
    actor: str
    action: str
    target_type: str
    target_id: str
    reason: str
    snapshot: dict[str, Any]
    created_at: datetime
