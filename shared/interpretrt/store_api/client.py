"""The Python clients of the store's API: `StoreClient` (sync) and `AsyncStoreClient`.

One method per endpoint; each returns the pydantic model of `schemas` (or raw bytes for npz,
safetensors and PNG payloads) and raises the `errors` hierarchy with the server's message:

    client = StoreClient("http://127.0.0.1:8001", token="dev-store-token")
    job = client.create_job("train", participant_id=7, payload={"policy_kind": "mlp"})
    job = client.claim_job(job.id, worker="trainer-1")   # Conflict if someone else holds it

Both clients share one definition per endpoint (`_Endpoints`): each builds a typed `Request[T]`
(method, path, parser, request arguments) and the client's `_send` does the I/O: `StoreClient`'s
returns `T`, `AsyncStoreClient`'s a coroutine of `T`, sent over `transport.StoreTransport`
(aiohttp under httpx: about 60% of httpx's own CPU per call). The `_endpoint` descriptor gives
each client that signature, so a type checker sees `store.get_job(...)` as `Job` on the sync
client and as awaitable on the async one. This module imports httpx and
pydantic (and aiohttp for that transport), never the server (SQLAlchemy, FastAPI).
"""

from __future__ import annotations

import functools
import json
from abc import ABC, abstractmethod
from collections.abc import Callable, Coroutine
from dataclasses import dataclass, field
from typing import Any, Concatenate, Generic, ParamSpec, Self, TypeVar, overload
from urllib.parse import quote

import httpx
from pydantic import BaseModel, Field, SecretStr, TypeAdapter, ValidationError
from pydantic_settings import BaseSettings, SettingsConfigDict

from interpretrt.store_api import protocol_schemas as p
from interpretrt.store_api import schemas as s
from interpretrt.store_api.errors import InvalidInput, StoreError, Unavailable, error_for_status

#: The header that carries the shared internal token.
TOKEN_HEADER = "X-Interpret-Store-Token"

T = TypeVar("T")
P = ParamSpec("P")


class StoreClientSettings(BaseSettings):
    """Where a worker or the gateway finds the store (`INTERPRET_STORE_URL`, `..._TOKEN`)."""

    model_config = SettingsConfigDict(env_prefix="INTERPRET_STORE_", env_file=".env",
                                      extra="ignore",
                                      hide_input_in_errors=True)

    #: The store's internal REST API: the one address every part (gateway, workers, simulator,
    #: command line) is given; there is no per-part variable for it.
    url: str = "http://127.0.0.1:8001"
    #: The internal token the store expects (its own `INTERPRET_STORE_TOKEN`, the same value).
    token: SecretStr = Field(SecretStr("dev-store-token"))
    #: Seconds a store call may take before the client gives up on it (a read, connect or write).
    timeout_s: float = 30.0


M = TypeVar("M", bound=BaseModel)


def _model(model: type[M]) -> Callable[[httpx.Response], M]:
    # Straight from the bytes: pydantic's JSON parser skips building Python dicts first.
    return lambda response: model.model_validate_json(response.content)


@functools.cache
def _list_adapter(model: type[BaseModel]) -> TypeAdapter[list[Any]]:
    # Cached: building a TypeAdapter generates a schema, far dearer than validating a reply.
    return TypeAdapter(list[model])  # type: ignore[valid-type]  # a class known at run time


def _models(model: type[M]) -> Callable[[httpx.Response], list[M]]:
    adapter = _list_adapter(model)
    return lambda response: adapter.validate_json(response.content)


def _bytes(response: httpx.Response) -> bytes:
    return response.content


#: The `code` of an `Unavailable` raised because no answer came (nothing from the store itself).
UNREACHABLE = "store_unreachable"


def _unreachable(base_url: httpx.URL, exc: httpx.TransportError) -> Unavailable:
    when = " in time" if isinstance(exc, httpx.TimeoutException) else ""
    return Unavailable(f"cannot reach the store at {base_url}{when}: {exc or exc!r}",
                       code=UNREACHABLE)


def _segment(value: str) -> str:
    """A string id as one path segment, percent-encoded: a job id holding `?`, `/` or `#`
    stays one segment (the store answers 404 or 422) instead of changing the request."""
    return quote(str(value), safe="")


def _raise_for_error(response: httpx.Response) -> None:
    if response.status_code < 400:
        return
    try:
        error = response.json()["error"]
        code, message, details = str(error["code"]), str(error["message"]), error.get("details")
    except (ValueError, KeyError, TypeError):
        code, message, details = "http_error", response.text[:500] or response.reason_phrase, None
    raise error_for_status(response.status_code, code, message, details)


def _validated(model: type[M], data: Any) -> M:
    """`data` as `model`, checked before sending; a mistake raises `InvalidInput` like the
    server would, so callers handle one exception hierarchy."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(part) for part in first["loc"]) or model.__name__
        details = [{"loc": [str(p) for p in e["loc"]], "msg": e["msg"], "type": e["type"]}
                   for e in exc.errors()]
        raise InvalidInput(f"{where}: {first['msg']}", code="invalid_input",
                           details=details, status=422) from exc


def _dump(body: BaseModel | dict[str, Any] | None) -> Any:
    if isinstance(body, BaseModel):
        return body.model_dump(mode="json", exclude_unset=True)
    return body


def _clean(params: dict[str, Any]) -> dict[str, Any]:
    return {key: value for key, value in params.items() if value is not None}


def _page(limit: int | None, after: int | None) -> dict[str, Any]:
    """A list's page: at most `limit` items after the id `after` (None: from the start, all)."""
    return _clean({"limit": limit, "after": after})


@dataclass(frozen=True, slots=True)
class Request(Generic[T]):
    """One store call: what to send (httpx's request arguments in `kwargs`) and how to read
    the reply into a `T`."""

    method: str
    path: str
    parse: Callable[[httpx.Response], T]
    kwargs: dict[str, Any] = field(default_factory=dict)


def _request(method: str, path: str, parse: Callable[[httpx.Response], T],
             **kwargs: Any) -> Request[T]:
    return Request(method, path, parse, kwargs)


class _endpoint(Generic[P, T]):
    """An endpoint method: `build(self, *args)` makes the `Request[T]`, the client sends it.

    On a `StoreClient` the bound method returns `T`, on an `AsyncStoreClient` a coroutine of
    `T` (the overloads of `__get__`), so both clients share one typed definition.
    """

    def __init__(self, build: Callable[Concatenate[Any, P], Request[T]]) -> None:
        self._build = build
        self.__doc__ = build.__doc__
        self.__name__ = build.__name__

    @overload
    def __get__(self, client: None, owner: type[Any]) -> Self: ...

    @overload
    def __get__(self, client: StoreClient, owner: type[Any]) -> Callable[P, T]: ...

    @overload
    def __get__(self, client: AsyncStoreClient,
                owner: type[Any]) -> Callable[P, Coroutine[Any, Any, T]]: ...

    def __get__(self, client: _Endpoints | None, owner: type[Any]) -> Any:
        if client is None:
            return self
        build, send = self._build, client._send

        def call(*args: Any, **kwargs: Any) -> Any:
            return send(build(client, *args, **kwargs))

        call.__name__ = call.__qualname__ = self.__name__
        call.__doc__ = self.__doc__
        return call


class _Endpoints(ABC):
    """The endpoint definitions; each subclass's `_send(request)` does the I/O."""

    @abstractmethod
    def _send(self, request: Request[Any]) -> Any:
        """Send one request and parse the reply (the sync and async clients each have one)."""

    # --- health -------------------------------------------------------------------------------

    @_endpoint
    def health(self) -> Request[s.Health]:
        return _request("GET", "/health", _model(s.Health))

    # --- studies and participants -------------------------------------------------------------

    @_endpoint
    def create_study(self, /, name: str, **fields: Any) -> Request[s.Study]:
        body = _validated(s.StudyCreate, {"name": name, **fields})
        return _request("POST", "/studies", _model(s.Study), json=_dump(body))

    @_endpoint
    def list_studies(self, *, limit: int | None = None,
                     after: int | None = None) -> Request[list[s.Study]]:
        return _request("GET", "/studies", _models(s.Study), params=_page(limit, after))

    @_endpoint
    def get_study(self, study_id: int) -> Request[s.Study]:
        return _request("GET", f"/studies/{study_id}", _model(s.Study))

    @_endpoint
    def create_participant(self, study_id: int, label: str | None = None,
                           condition: s.Condition | None = None) -> Request[s.Participant]:
        body = _clean({"label": label, "condition": condition})
        return _request("POST", f"/studies/{study_id}/participants", _model(s.Participant),
                        json=body)

    @_endpoint
    def list_participants(self, study_id: int, *, limit: int | None = None,
                          after: int | None = None) -> Request[list[s.Participant]]:
        return _request("GET", f"/studies/{study_id}/participants", _models(s.Participant),
                        params=_page(limit, after))

    @_endpoint
    def get_participant(self, participant_id: int) -> Request[s.Participant]:
        return _request("GET", f"/participants/{participant_id}", _model(s.Participant))

    @_endpoint
    def join(self, join_code: str) -> Request[s.ParticipantCredentials]:
        """Redeem a join code: a fresh participant token (any earlier token stops working)."""
        return _request("POST", "/participants/join", _model(s.ParticipantCredentials),
                        json={"join_code": join_code})

    @_endpoint
    def authenticate(self, token: str) -> Request[s.Participant]:
        """The participant a token belongs to; `Unauthorized` if none."""
        return _request("POST", "/participants/authenticate", _model(s.Participant),
                        json={"token": token})

    @_endpoint
    def participant_status(self, participant_id: int) -> Request[s.ParticipantStatus]:
        """The participant, its agent's current policy and its study's minimum of tests."""
        return _request("GET", f"/participants/{participant_id}/status",
                        _model(s.ParticipantStatus))

    @_endpoint
    def get_agent(self, participant_id: int) -> Request[s.Agent]:
        return _request("GET", f"/participants/{participant_id}/agent", _model(s.Agent))

    @_endpoint
    def set_structure(self, participant_id: int, structure: s.StructureRecord | dict[str, Any],
                      job_id: str | None = None) -> Request[s.Agent]:
        """Make `structure` the agent's current structure (the restructurer's output)."""
        record = _validated(s.StructureRecord, structure)
        body = {"structure": record.model_dump(mode="json"), "job_id": job_id}
        return _request("PUT", f"/participants/{participant_id}/agent/structure",
                        _model(s.Agent), json=body)

    # --- instructions -------------------------------------------------------------------------

    @_endpoint
    def add_instruction(self, participant_id: int, text: str,
                        used: bool = True) -> Request[s.Instruction]:
        return _request("POST", f"/participants/{participant_id}/instructions",
                        _model(s.Instruction), json={"text": text, "used": used})

    @_endpoint
    def list_instructions(self, participant_id: int,
                          used: bool | None = None) -> Request[list[s.Instruction]]:
        return _request("GET", f"/participants/{participant_id}/instructions",
                        _models(s.Instruction), params=_clean({"used": used}))

    @_endpoint
    def set_instruction_used(self, instruction_id: int, used: bool) -> Request[s.Instruction]:
        return _request("PATCH", f"/instructions/{instruction_id}", _model(s.Instruction),
                        json={"used": used})

    @_endpoint
    def edit_instruction_text(self, instruction_id: int, text: str) -> Request[s.Instruction]:
        """New wording; the store logs `instruction_edited` with the old and the new text."""
        return _request("PATCH", f"/instructions/{instruction_id}/text", _model(s.Instruction),
                        json={"text": text})

    @_endpoint
    def reorder_instructions(self, participant_id: int,
                             ids: list[int]) -> Request[list[s.Instruction]]:
        return _request("PUT", f"/participants/{participant_id}/instructions/order",
                        _models(s.Instruction), json={"ids": ids})

    @_endpoint
    def delete_instruction(self, instruction_id: int, actor: str,
                           reason: str = "") -> Request[s.AuditEntry]:
        """An experimenter's deletion; it is recorded in the audit log."""
        return _request("DELETE", f"/instructions/{instruction_id}", _model(s.AuditEntry),
                        json={"actor": actor, "reason": reason})

    # --- demonstrations -----------------------------------------------------------------------

    @_endpoint
    def add_demonstration(self, participant_id: int, npz: bytes, used: bool = True,
                          thumbnail: bytes | None = None, *, interrupted: bool = False,
                          note: str = "", drive_key: str | None = None) -> Request[s.Demonstration]:
        """Upload `Demonstration.to_npz()` bytes (and an optional PNG thumbnail). A live drive's
        `drive_key` makes the upload idempotent: the drive's existing record comes back."""
        files: dict[str, Any] = {"demonstration": ("demonstration.npz", npz,
                                                   "application/octet-stream")}
        if thumbnail is not None:
            files["thumbnail"] = ("thumbnail.png", thumbnail, "image/png")
        return _request("POST", f"/participants/{participant_id}/demonstrations",
                        _model(s.Demonstration), files=files,
                        data={"used": "true" if used else "false",
                              "interrupted": "true" if interrupted else "false",
                              "note": note, **_clean({"drive_key": drive_key})})

    @_endpoint
    def list_demonstrations(self, participant_id: int, used: bool | None = None,
                            discarded: bool | None = None, *, limit: int | None = None,
                            after: int | None = None) -> Request[list[s.Demonstration]]:
        return _request("GET", f"/participants/{participant_id}/demonstrations",
                        _models(s.Demonstration),
                        params=_clean({"used": used, "discarded": discarded,
                                       **_page(limit, after)}))

    @_endpoint
    def discard_demonstration(self, demonstration_id: int) -> Request[s.Demonstration]:
        return _request("POST", f"/demonstrations/{demonstration_id}/discard",
                        _model(s.Demonstration))

    @_endpoint
    def get_demonstration(self, demonstration_id: int) -> Request[s.Demonstration]:
        return _request("GET", f"/demonstrations/{demonstration_id}", _model(s.Demonstration))

    @_endpoint
    def demonstration_npz(self, demonstration_id: int) -> Request[bytes]:
        """The npz bytes; read them with `Demonstration.from_npz`."""
        return _request("GET", f"/demonstrations/{demonstration_id}/npz", _bytes)

    @_endpoint
    def demonstration_thumbnail(self, demonstration_id: int) -> Request[bytes]:
        return _request("GET", f"/demonstrations/{demonstration_id}/thumbnail", _bytes)

    @_endpoint
    def set_demonstration_thumbnail(self, demonstration_id: int,
                                    png: bytes) -> Request[s.Demonstration]:
        return _request("PUT", f"/demonstrations/{demonstration_id}/thumbnail",
                        _model(s.Demonstration), content=png,
                        headers={"Content-Type": "image/png"})

    @_endpoint
    def set_demonstration_used(self, demonstration_id: int, used: bool) -> Request[s.Demonstration]:
        return _request("PATCH", f"/demonstrations/{demonstration_id}",
                        _model(s.Demonstration), json={"used": used})

    @_endpoint
    def delete_demonstration(self, demonstration_id: int, actor: str,
                             reason: str = "") -> Request[s.AuditEntry]:
        """An experimenter's deletion; it is recorded in the audit log."""
        return _request("DELETE", f"/demonstrations/{demonstration_id}", _model(s.AuditEntry),
                        json={"actor": actor, "reason": reason})

    # --- policies -----------------------------------------------------------------------------

    @_endpoint
    def create_policy(self, participant_id: int, meta: s.PolicyCreate | dict[str, Any],
                      weights: bytes) -> Request[s.Policy]:
        """Store a trained policy: its metadata and its safetensors artefact."""
        body = _validated(s.PolicyCreate, meta).model_dump(mode="json")
        files = {"weights": ("policy.safetensors", weights, "application/octet-stream")}
        return _request("POST", f"/participants/{participant_id}/policies", _model(s.Policy),
                        files=files, data={"meta": json.dumps(body)})

    @_endpoint
    def list_policies(self, participant_id: int) -> Request[list[s.Policy]]:
        return _request("GET", f"/participants/{participant_id}/policies", _models(s.Policy))

    @_endpoint
    def get_policy(self, policy_id: int) -> Request[s.Policy]:
        return _request("GET", f"/policies/{policy_id}", _model(s.Policy))

    @_endpoint
    def policy_weights(self, policy_id: int) -> Request[bytes]:
        """The safetensors artefact (`interpretrt.policy.artifact`)."""
        return _request("GET", f"/policies/{policy_id}/weights", _bytes)

    @_endpoint
    def update_policy(self, policy_id: int, nominal_eas: float | None = None,
                      summary: str | None = None, *, job_id: str | None = None,
                      attempt: int | None = None) -> Request[s.Policy]:
        body = _clean({"nominal_eas": nominal_eas, "summary": summary, "job_id": job_id,
                       "attempt": attempt})
        return _request("PATCH", f"/policies/{policy_id}", _model(s.Policy), json=body)

    # --- rollouts, evaluations, history, submission -------------------------------------------

    @_endpoint
    def create_rollout(self, policy_id: int, meta: s.RolloutCreate | dict[str, Any],
                       trajectory: bytes | None = None,
                       thumbnail: bytes | None = None) -> Request[s.Rollout]:
        """Record a rollout; `trajectory` is an npz of its per-step arrays (for replays)."""
        body = _validated(s.RolloutCreate, meta).model_dump(mode="json")
        files: dict[str, Any] = {}
        if trajectory is not None:
            files["trajectory"] = ("trajectory.npz", trajectory, "application/octet-stream")
        if thumbnail is not None:
            files["thumbnail"] = ("thumbnail.png", thumbnail, "image/png")
        return _request("POST", f"/policies/{policy_id}/rollouts", _model(s.Rollout),
                        data={"meta": json.dumps(body)}, files=files or None)

    @_endpoint
    def list_rollouts(self, policy_id: int, *, limit: int | None = None,
                      after: int | None = None) -> Request[list[s.Rollout]]:
        return _request("GET", f"/policies/{policy_id}/rollouts", _models(s.Rollout),
                        params=_page(limit, after))

    @_endpoint
    def get_rollout(self, rollout_id: int) -> Request[s.Rollout]:
        return _request("GET", f"/rollouts/{rollout_id}", _model(s.Rollout))

    @_endpoint
    def rollout_trajectory(self, rollout_id: int) -> Request[bytes]:
        return _request("GET", f"/rollouts/{rollout_id}/trajectory", _bytes)

    @_endpoint
    def rollout_thumbnail(self, rollout_id: int) -> Request[bytes]:
        return _request("GET", f"/rollouts/{rollout_id}/thumbnail", _bytes)

    @_endpoint
    def create_evaluation(self, policy_id: int,
                          meta: s.EvaluationCreate | dict[str, Any]) -> Request[s.Evaluation]:
        body = _validated(s.EvaluationCreate, meta).model_dump(mode="json")
        return _request("POST", f"/policies/{policy_id}/evaluations", _model(s.Evaluation),
                        json=body)

    @_endpoint
    def list_evaluations(self, policy_id: int, *, limit: int | None = None,
                         after: int | None = None) -> Request[list[s.Evaluation]]:
        return _request("GET", f"/policies/{policy_id}/evaluations", _models(s.Evaluation),
                        params=_page(limit, after))

    @_endpoint
    def get_evaluation(self, evaluation_id: int) -> Request[s.Evaluation]:
        return _request("GET", f"/evaluations/{evaluation_id}", _model(s.Evaluation))

    @_endpoint
    def add_history(self, participant_id: int, policy_id: int, nominal_eas: float | None = None,
                    rollout_id: int | None = None, *, job_id: str | None = None,
                    attempt: int | None = None) -> Request[s.HistoryEntry]:
        """One performance-history entry per policy (the existing one if it has it); with
        `job_id` and `attempt`, refused (`Conflict` `claim_lost`) once that claim is void."""
        body = _clean({"policy_id": policy_id, "nominal_eas": nominal_eas,
                       "rollout_id": rollout_id, "job_id": job_id, "attempt": attempt})
        return _request("POST", f"/participants/{participant_id}/history",
                        _model(s.HistoryEntry), json=body)

    @_endpoint
    def history(self, participant_id: int) -> Request[list[s.HistoryEntry]]:
        return _request("GET", f"/participants/{participant_id}/history",
                        _models(s.HistoryEntry))

    @_endpoint
    def submit(self, participant_id: int, policy_id: int | None = None, *,
               history_entry_id: int | None = None) -> Request[s.Participant]:
        """Submit a trial as the final agent (default: the newest); `Conflict` until the
        participant has tested enough, and for any other trial once one was submitted."""
        body = _clean({"policy_id": policy_id, "history_entry_id": history_entry_id})
        return _request("POST", f"/participants/{participant_id}/submission",
                        _model(s.Participant), json=body)

    @_endpoint
    def get_submission(self, participant_id: int) -> Request[p.SubmissionView]:
        return _request("GET", f"/participants/{participant_id}/submission",
                        _model(p.SubmissionView))

    @_endpoint
    def set_submission_evaluation_job(self, participant_id: int,
                                      job_id: str) -> Request[p.SubmissionView]:
        return _request("PUT", f"/participants/{participant_id}/submission/evaluation-job",
                        _model(p.SubmissionView), json={"job_id": job_id})

    @_endpoint
    def set_submission_evaluation(self, participant_id: int, bonus_eas: float,
                                  job_id: str | None = None) -> Request[p.SubmissionView]:
        return _request("PUT", f"/participants/{participant_id}/submission/evaluation",
                        _model(p.SubmissionView),
                        json=_clean({"bonus_eas": bonus_eas, "job_id": job_id}))

    # --- the study protocol -------------------------------------------------------------------

    @_endpoint
    def protocol(self, participant_id: int) -> Request[p.ProtocolStatus]:
        return _request("GET", f"/participants/{participant_id}/protocol",
                        _model(p.ProtocolStatus))

    @_endpoint
    def consent(self, participant_id: int, agree: bool) -> Request[p.ProtocolStatus]:
        return _request("POST", f"/participants/{participant_id}/consent",
                        _model(p.ProtocolStatus), json={"agree": agree})

    @_endpoint
    def answer_survey(self, participant_id: int, form: p.SurveyForm,
                      answers: dict[str, Any]) -> Request[p.SurveyResponse]:
        return _request("POST", f"/participants/{participant_id}/surveys/{form}",
                        _model(p.SurveyResponse), json={"answers": answers})

    @_endpoint
    def list_surveys(self, participant_id: int) -> Request[list[p.SurveyResponse]]:
        return _request("GET", f"/participants/{participant_id}/surveys",
                        _models(p.SurveyResponse))

    @_endpoint
    def add_practice_attempt(self, participant_id: int, *, track_seed: int, progress: float,
                             average_speed: float, steps: int) -> Request[p.PracticeStatus]:
        return _request("POST", f"/participants/{participant_id}/practice-attempts",
                        _model(p.PracticeStatus),
                        json={"track_seed": track_seed, "progress": progress,
                              "average_speed": average_speed, "steps": steps})

    @_endpoint
    def finish(self, participant_id: int) -> Request[p.ProtocolStatus]:
        return _request("POST", f"/participants/{participant_id}/finish",
                        _model(p.ProtocolStatus))

    @_endpoint
    def withdraw(self, participant_id: int, reason: str = "") -> Request[p.ProtocolStatus]:
        return _request("POST", f"/participants/{participant_id}/withdraw",
                        _model(p.ProtocolStatus), json={"reason": reason})

    @_endpoint
    def add_event(self, participant_id: int, kind: str,
                  detail: dict[str, Any] | None = None) -> Request[p.Event]:
        return _request("POST", f"/participants/{participant_id}/events", _model(p.Event),
                        json={"kind": kind, "detail": detail or {}})

    @_endpoint
    def list_events(self, participant_id: int) -> Request[list[p.Event]]:
        return _request("GET", f"/participants/{participant_id}/events", _models(p.Event))

    @_endpoint
    def study_events(self, study_id: int) -> Request[list[p.Event]]:
        return _request("GET", f"/studies/{study_id}/events", _models(p.Event))

    @_endpoint
    def study_surveys(self, study_id: int) -> Request[list[p.SurveyResponse]]:
        return _request("GET", f"/studies/{study_id}/surveys", _models(p.SurveyResponse))

    @_endpoint
    def study_practice_attempts(self, study_id: int) -> Request[list[p.PracticeAttempt]]:
        return _request("GET", f"/studies/{study_id}/practice-attempts",
                        _models(p.PracticeAttempt))

    @_endpoint
    def study_submissions(self, study_id: int) -> Request[list[p.SubmissionView]]:
        return _request("GET", f"/studies/{study_id}/submissions", _models(p.SubmissionView))

    # --- jobs ---------------------------------------------------------------------------------

    @_endpoint
    def create_job(self, kind: s.JobKind, *, id: str | None = None,
                   participant_id: int | None = None, parent_id: str | None = None,
                   payload: dict[str, Any] | None = None, lease_seconds: float | None = None,
                   max_attempts: int | None = None) -> Request[s.Job]:
        """Create a `queued` job; with an existing `id` this returns that job (idempotent)."""
        body = _clean({"kind": kind, "id": id, "participant_id": participant_id,
                       "parent_id": parent_id, "payload": payload,
                       "lease_seconds": lease_seconds, "max_attempts": max_attempts})
        return _request("POST", "/jobs", _model(s.Job), json=body)

    @_endpoint
    def get_job(self, job_id: str) -> Request[s.Job]:
        return _request("GET", f"/jobs/{_segment(job_id)}", _model(s.Job))

    @_endpoint
    def list_jobs(self, *, state: s.JobState | None = None, kind: s.JobKind | None = None,
                  participant_id: int | None = None, parent_id: str | None = None,
                  limit: int = 100) -> Request[list[s.Job]]:
        params = _clean({"state": state, "kind": kind, "participant_id": participant_id,
                         "parent_id": parent_id, "limit": limit})
        return _request("GET", "/jobs", _models(s.Job), params=params)

    @_endpoint
    def claim_job(self, job_id: str, worker: str) -> Request[s.Job]:
        """`queued` (or `running` past its lease) -> `running`; `Conflict` if someone holds it."""
        return _request("POST", f"/jobs/{_segment(job_id)}/claim", _model(s.Job),
                        json={"worker": worker})

    @_endpoint
    def report_progress(self, job_id: str, fraction: float, stage: str | None = None,
                        message: str | None = None, attempt: int | None = None) -> Request[s.Job]:
        """Progress in [0, 1]; also renews the lease. A stage change closes the previous stage's
        timing. `attempt` (from the claim) makes a report from a superseded attempt a `Conflict`."""
        body = _clean({"fraction": fraction, "stage": stage, "message": message,
                       "attempt": attempt})
        return _request("POST", f"/jobs/{_segment(job_id)}/progress", _model(s.Job), json=body)

    @_endpoint
    def complete_job(self, job_id: str, result: dict[str, Any] | None = None,
                     timings: dict[str, float] | None = None) -> Request[s.Job]:
        """`running` -> `succeeded`; completing a succeeded job again is a no-op."""
        body = {"result": result or {}, "timings": timings or {}}
        return _request("POST", f"/jobs/{_segment(job_id)}/complete", _model(s.Job), json=body)

    @_endpoint
    def fail_job(self, job_id: str, error: str, retryable: bool = False,
                 attempt: int | None = None) -> Request[s.Job]:
        """Record a failure: back to `queued` if retryable and attempts remain, else `failed`."""
        body = _clean({"error": error, "retryable": retryable, "attempt": attempt})
        return _request("POST", f"/jobs/{_segment(job_id)}/fail", _model(s.Job), json=body)

    @_endpoint
    def requeue_job(self, job_id: str) -> Request[s.Job]:
        """The reconciler's mark that it sent the job again (resets the queued clock)."""
        return _request("POST", f"/jobs/{_segment(job_id)}/requeue", _model(s.Job))

    @_endpoint
    def reconcile_listing(self, queued_older_than_s: float = 60.0) -> Request[s.ReconcileListing]:
        """Jobs `running` past their deadline and jobs `queued` longer than the given seconds."""
        return _request("GET", "/jobs/reconcile", _model(s.ReconcileListing),
                        params={"queued_older_than_s": queued_older_than_s})

    # --- audit --------------------------------------------------------------------------------

    @_endpoint
    def audit_log(self, limit: int = 100, *,
                  after: int | None = None) -> Request[list[s.AuditEntry]]:
        """The newest entries first; `after`: the id of the last entry of the previous page."""
        return _request("GET", "/audit", _models(s.AuditEntry), params=_page(limit, after))


class StoreClient(_Endpoints):
    """Synchronous client of the store's API (thread-safe: httpx.Client is)."""

    def __init__(self, base_url: str, token: str, *, timeout_s: float = 30.0,
                 transport: httpx.BaseTransport | None = None) -> None:
        self._http = httpx.Client(
            base_url=base_url.rstrip("/"), headers={TOKEN_HEADER: token}, timeout=timeout_s,
            # Retries cover refused connections only (a store restarting), never a sent request.
            transport=transport or httpx.HTTPTransport(retries=2),
        )

    @classmethod
    def from_settings(cls, settings: StoreClientSettings | None = None) -> StoreClient:
        settings = settings or StoreClientSettings()
        return cls(settings.url, settings.token.get_secret_value(), timeout_s=settings.timeout_s)

    def _send(self, request: Request[T]) -> T:
        try:
            response = self._http.request(request.method, request.path, **request.kwargs)
        except httpx.TransportError as exc:
            raise _unreachable(self._http.base_url, exc) from exc
        _raise_for_error(response)
        return request.parse(response)

    def close(self) -> None:
        self._http.close()

    def __enter__(self) -> StoreClient:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()


def _async_transport(base_url: str, max_connections: int) -> httpx.AsyncBaseTransport:
    """aiohttp's transport for the usual `http://` store, httpx's own otherwise (TLS).

    Either way at most `max_connections` requests are in flight and a refused connection is
    tried again twice (a store restarting), never a request that was sent.
    """
    if httpx.URL(base_url).scheme == "http":
        from interpretrt.store_api.transport import StoreTransport

        return StoreTransport(max_connections=max_connections)
    limits = httpx.Limits(max_connections=max_connections,
                          max_keepalive_connections=max_connections)
    return httpx.AsyncHTTPTransport(retries=2, limits=limits)


class AsyncStoreClient(_Endpoints):
    """Asynchronous client: the same methods as `StoreClient`, each returning a coroutine."""

    def __init__(self, base_url: str, token: str, *, timeout_s: float = 30.0,
                 transport: httpx.AsyncBaseTransport | None = None,
                 max_connections: int = 16) -> None:
        self._http = httpx.AsyncClient(
            base_url=base_url.rstrip("/"), headers={TOKEN_HEADER: token}, timeout=timeout_s,
            transport=transport or _async_transport(base_url, max_connections),
        )

    @classmethod
    def from_settings(cls, settings: StoreClientSettings | None = None,
                      max_connections: int = 16) -> AsyncStoreClient:
        settings = settings or StoreClientSettings()
        return cls(settings.url, settings.token.get_secret_value(), timeout_s=settings.timeout_s,
                   max_connections=max_connections)

    async def _send(self, request: Request[T]) -> T:
        try:
            response = await self._http.request(request.method, request.path, **request.kwargs)
        except httpx.TransportError as exc:
            raise _unreachable(self._http.base_url, exc) from exc
        _raise_for_error(response)
        return request.parse(response)

    async def aclose(self) -> None:
        await self._http.aclose()

    async def __aenter__(self) -> AsyncStoreClient:
        return self

    async def __aexit__(self, *_: object) -> None:
        await self.aclose()


__all__ = ["AsyncStoreClient", "StoreClient", "StoreClientSettings", "StoreError",
           "TOKEN_HEADER"]
