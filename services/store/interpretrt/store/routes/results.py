"""What training and testing produce: policies (with their safetensors weights), rollouts (with
an optional trajectory npz and thumbnail) and evaluation results.

A policy remembers the instructions and demonstrations it was trained on as a snapshot, so a
later change of the "used" flags (or an experimenter's deletion) never rewrites its history.
"""

from __future__ import annotations

import json
from typing import Annotated, Any, TypeVar

from fastapi import APIRouter, File, Form, Response, UploadFile, status
from pydantic import BaseModel, ValidationError
from sqlalchemy import select
from sqlalchemy.orm import Session
from starlette.concurrency import run_in_threadpool

from interpretrt.input_rules import check_json_value, loads_json
from interpretrt.store import protocol as rules
from interpretrt.store.deps import (
    DbDep,
    IdPath,
    PageDep,
    SettingsDep,
    get_or_404,
    rows_of_participant,
)
from interpretrt.store.models import (
    DemonstrationRow,
    EvaluationRow,
    InstructionRow,
    JobRow,
    ParticipantRow,
    PolicyRow,
    RolloutRow,
)
from interpretrt.store.payloads import check_png, read_upload, safetensors_metadata
from interpretrt.store.result_keys import check_claim, insert_once
from interpretrt.store.views import evaluation_view, policy_view, rollout_view
from interpretrt.store_api import schemas as s
from interpretrt.store_api.errors import Conflict, InvalidInput, NotFound

router = APIRouter()

BINARY = "application/octet-stream"
ModelT = TypeVar("ModelT", bound=BaseModel)


def parse_meta(raw: str, model: type[ModelT]) -> ModelT:
    """The JSON `meta` form field of a multipart upload, validated like a JSON body."""
    try:
        data = loads_json(raw)
    except ValueError as exc:  # not JSON, or nested too deeply
        raise InvalidInput(f"meta is not JSON ({exc}); send the {model.__name__} fields as a "
                           "JSON object", code="invalid_input") from exc
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(part) for part in first["loc"]) or "meta"
        details = [{"loc": ["meta", *map(str, e["loc"])], "msg": e["msg"], "type": e["type"]}
                   for e in exc.errors()]
        raise InvalidInput(f"meta.{where}: {first['msg']}", code="invalid_input",
                           details=details) from exc


def _check_job(session: Session, job_id: str | None) -> None:
    if job_id is not None and session.get(JobRow, job_id) is None:
        raise InvalidInput(f"no job with id {job_id!r}; send the id of the job that produced "
                           "this record, or leave job_id out", code="unknown_job")


def _check_owned(session: Session, model: Any, ids: list[int], participant_id: int,
                 what: str) -> None:
    if not ids:
        return
    found = set(session.scalars(select(model.id).where(model.id.in_(ids),
                                                       model.participant_id == participant_id)))
    missing = sorted(set(ids) - found)
    if missing:
        raise InvalidInput(f"participant {participant_id} has no {what} with id(s) {missing}",
                           code=f"unknown_{what}")


# --- policies -------------------------------------------------------------------------------


@router.post("/participants/{participant_id}/policies", status_code=status.HTTP_201_CREATED)
async def create_policy(participant_id: IdPath, db: DbDep, settings: SettingsDep,
                        meta: Annotated[str, Form()], response: Response,
                        weights: Annotated[UploadFile, File()]) -> s.Policy:
    """Store a policy; the job's policy again (200) if its `job_id` already has one."""
    body = parse_meta(meta, s.PolicyCreate)
    data = await read_upload(weights, settings.max_blob_bytes, "weights")
    policy, created = await run_in_threadpool(_store_policy, db, participant_id, body, data)
    if not created:
        response.status_code = status.HTTP_200_OK
    return policy


def _store_policy(db: DbDep, participant_id: int, body: s.PolicyCreate,
                  data: bytes) -> tuple[s.Policy, bool]:
    artifact_meta = safetensors_metadata(data)
    if artifact_meta.get("kind", body.kind) != body.kind:
        raise InvalidInput(f"meta.kind is {body.kind!r} but the artefact says "
                           f"{artifact_meta['kind']!r}; send the artefact's kind",
                           code="kind_mismatch")
    with db.transaction() as session:
        get_or_404(session, ParticipantRow, participant_id, "participant")
        _check_job(session, body.job_id)
        check_claim(session, body.job_id, body.attempt)
        _check_owned(session, InstructionRow, [i.id for i in body.instructions],
                     participant_id, "instruction")
        _check_owned(session, DemonstrationRow, body.demonstration_ids, participant_id,
                     "demonstration")
        row = PolicyRow(participant_id=participant_id, job_id=body.job_id, kind=body.kind,
                        instructions=[i.model_dump() for i in body.instructions],
                        demonstration_ids=list(body.demonstration_ids),
                        variables=body.variables, description=body.description,
                        connections=body.connections, code=body.code, summary=body.summary,
                        loss_curve=list(body.loss_curve), nominal_eas=body.nominal_eas,
                        weights=data, weights_bytes=len(data))
        row, created = insert_once(session, row, lambda: _policy_of_job(session, body.job_id))
        if row.participant_id != participant_id:
            raise Conflict(f"job {body.job_id} already stored policy {row.id} of participant "
                           f"{row.participant_id}; send this participant's own job id",
                           code="job_id_taken")
        session.flush()
        return policy_view(row), created


def _policy_of_job(session: Session, job_id: str | None) -> PolicyRow | None:
    if job_id is None:
        return None
    return session.scalars(select(PolicyRow).where(PolicyRow.job_id == job_id)).first()


@router.get("/participants/{participant_id}/policies")
def list_policies(participant_id: IdPath, db: DbDep) -> list[s.Policy]:
    with db.read() as session:
        rows = rows_of_participant(session, participant_id, PolicyRow, order_by=(PolicyRow.id,))
        return [policy_view(row) for row in rows]


@router.get("/policies/{policy_id}")
def get_policy(policy_id: IdPath, db: DbDep) -> s.Policy:
    with db.read() as session:
        return policy_view(get_or_404(session, PolicyRow, policy_id, "policy"))


@router.patch("/policies/{policy_id}")
def update_policy(policy_id: IdPath, body: s.PolicyUpdate, db: DbDep) -> s.Policy:
    with db.transaction() as session:
        row = get_or_404(session, PolicyRow, policy_id, "policy")
        check_claim(session, body.job_id, body.attempt)
        if "nominal_eas" in body.model_fields_set:
            row.nominal_eas = body.nominal_eas
        if body.summary is not None:
            row.summary = body.summary
        session.flush()
        return policy_view(row)


@router.get("/policies/{policy_id}/weights", response_class=Response,
            responses={200: {"content": {BINARY: {}}}})
def policy_weights(policy_id: IdPath, db: DbDep) -> Response:
    with db.read() as session:
        data = session.scalar(select(PolicyRow.weights).where(PolicyRow.id == policy_id))
    if data is None:
        raise NotFound(f"no policy with id {policy_id}", code="policy_not_found")
    return Response(content=bytes(data), media_type=BINARY)


# --- rollouts -------------------------------------------------------------------------------


@router.post("/policies/{policy_id}/rollouts", status_code=status.HTTP_201_CREATED)
async def create_rollout(policy_id: IdPath, db: DbDep, settings: SettingsDep,
                         meta: Annotated[str, Form()], response: Response,
                         trajectory: Annotated[UploadFile | None, File()] = None,
                         thumbnail: Annotated[UploadFile | None, File()] = None) -> s.Rollout:
    body = parse_meta(meta, s.RolloutCreate)
    limit = settings.max_blob_bytes
    npz = None if trajectory is None else await read_upload(trajectory, limit, "trajectory")
    png = None
    if thumbnail is not None:
        png = check_png(await read_upload(thumbnail, limit, "thumbnail"))
    rollout, created = await run_in_threadpool(_store_rollout, db, policy_id, body, npz, png)
    if not created:  # the job's rollout of this purpose exists: it is the answer
        response.status_code = status.HTTP_200_OK
    return rollout


def _store_rollout(db: DbDep, policy_id: int, body: s.RolloutCreate, npz: bytes | None,
                   png: bytes | None) -> tuple[s.Rollout, bool]:
    if npz is not None and not npz.startswith(b"PK"):
        raise InvalidInput("trajectory is not an npz archive; send numpy.savez bytes",
                           code="invalid_trajectory")
    _check_json("metrics", body.metrics)
    _check_json("start", body.start)
    with db.transaction() as session:
        policy = get_or_404(session, PolicyRow, policy_id, "policy")
        _check_job(session, body.job_id)
        check_claim(session, body.job_id, body.attempt)
        if body.job_id is None and body.purpose == "test":  # a participant's own test drive
            participant = get_or_404(session, ParticipantRow, policy.participant_id,
                                     "participant")
            rules.require_teaching(participant, "testing the agent")
            rules.log_event(session, participant.id, "test", policy_id=policy.id,
                            start=body.start, eas=body.eas)
        row = RolloutRow(policy_id=policy.id, participant_id=policy.participant_id,
                         job_id=body.job_id, purpose=body.purpose, track_seed=body.track_seed,
                         start=body.start, metrics=body.metrics, eas=body.eas,
                         trajectory=npz, has_trajectory=npz is not None, thumbnail=png,
                         has_thumbnail=png is not None)
        row, created = insert_once(session, row, lambda: _rollout_of_job(session, body))
        if row.policy_id != policy_id:
            raise Conflict(f"job {body.job_id} already stored its {body.purpose} rollout "
                           f"{row.id}, of policy {row.policy_id}", code="job_id_taken")
        session.flush()
        return rollout_view(row), created


def _rollout_of_job(session: Session, body: s.RolloutCreate) -> RolloutRow | None:
    if body.job_id is None:
        return None
    return session.scalars(select(RolloutRow).where(RolloutRow.job_id == body.job_id,
                                                    RolloutRow.purpose == body.purpose)).first()


def _check_json(name: str, value: Any) -> None:
    # NaN is not JSON: PostgreSQL would refuse it and SQLite would keep an unreadable value.
    try:
        json.dumps(value, allow_nan=False)
    except ValueError as exc:
        raise InvalidInput(f"{name} holds NaN or infinity; send finite numbers",
                           code="invalid_input") from exc
    try:
        check_json_value(value)
    except ValueError as exc:  # nested too deeply, or a string PostgreSQL cannot hold
        raise InvalidInput(f"{name}: {exc}", code="invalid_input") from exc


@router.get("/policies/{policy_id}/rollouts")
def list_rollouts(policy_id: IdPath, db: DbDep, page: PageDep) -> list[s.Rollout]:
    with db.read() as session:
        get_or_404(session, PolicyRow, policy_id, "policy")
        rows = session.scalars(select(RolloutRow)
                               .where(RolloutRow.policy_id == policy_id,
                                      *page.where(RolloutRow.id))
                               .order_by(RolloutRow.id).limit(page.limit))
        return [rollout_view(row) for row in rows]


@router.get("/rollouts/{rollout_id}")
def get_rollout(rollout_id: IdPath, db: DbDep) -> s.Rollout:
    with db.read() as session:
        return rollout_view(get_or_404(session, RolloutRow, rollout_id, "rollout"))


def _rollout_blob(db: DbDep, rollout_id: int, column: Any, what: str, media: str) -> Response:
    with db.read() as session:
        get_or_404(session, RolloutRow, rollout_id, "rollout")
        data = session.scalar(select(column).where(RolloutRow.id == rollout_id))
    if data is None:
        raise NotFound(f"rollout {rollout_id} has no {what}", code=f"{what}_not_found")
    return Response(content=bytes(data), media_type=media)


@router.get("/rollouts/{rollout_id}/trajectory", response_class=Response,
            responses={200: {"content": {BINARY: {}}}})
def rollout_trajectory(rollout_id: IdPath, db: DbDep) -> Response:
    return _rollout_blob(db, rollout_id, RolloutRow.trajectory, "trajectory", BINARY)


@router.get("/rollouts/{rollout_id}/thumbnail", response_class=Response,
            responses={200: {"content": {"image/png": {}}}})
def rollout_thumbnail(rollout_id: IdPath, db: DbDep) -> Response:
    return _rollout_blob(db, rollout_id, RolloutRow.thumbnail, "thumbnail", "image/png")


# --- evaluations ----------------------------------------------------------------------------


@router.post("/policies/{policy_id}/evaluations", status_code=status.HTTP_201_CREATED)
def create_evaluation(policy_id: IdPath, body: s.EvaluationCreate, db: DbDep) -> s.Evaluation:
    _check_json("summary", body.summary)
    _check_json("results", body.results)
    with db.transaction() as session:
        get_or_404(session, PolicyRow, policy_id, "policy")
        _check_job(session, body.job_id)
        row = EvaluationRow(policy_id=policy_id, job_id=body.job_id, suite=body.suite,
                            summary=body.summary, results=body.results)
        session.add(row)
        session.flush()
        return evaluation_view(row)


@router.get("/policies/{policy_id}/evaluations")
def list_evaluations(policy_id: IdPath, db: DbDep, page: PageDep) -> list[s.Evaluation]:
    with db.read() as session:
        get_or_404(session, PolicyRow, policy_id, "policy")
        rows = session.scalars(select(EvaluationRow)
                               .where(EvaluationRow.policy_id == policy_id,
                                      *page.where(EvaluationRow.id))
                               .order_by(EvaluationRow.id).limit(page.limit))
        return [evaluation_view(row) for row in rows]


@router.get("/evaluations/{evaluation_id}")
def get_evaluation(evaluation_id: IdPath, db: DbDep) -> s.Evaluation:
    with db.read() as session:
        return evaluation_view(get_or_404(session, EvaluationRow, evaluation_id, "evaluation"))
