"""The simulator service's FastAPI application: `create_app(settings=None, sink=None)`.

Routes: `/health`; `WS /v1/drive` (live driving, see `protocol.py`); `GET /v1/tracks/{seed}`;
`POST /v1/rollouts` (and `/v1/rollouts/stream`, the same drive streamed as NDJSON while it
is computed); `POST /v1/evaluations`; `GET`/`DELETE /v1/demonstrations/{id}`;
`GET /v1/sessions/{id}`. A request the simulator cannot serve gets a 422 whose `detail` names the
field, in FastAPI's own validation-error shape, so clients read one format.
"""

from __future__ import annotations

import functools
import time
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from typing import Annotated, Any

from fastapi import Depends, FastAPI, HTTPException, Path, Request, WebSocket
from fastapi.exceptions import RequestValidationError
from fastapi.responses import Response, StreamingResponse

from interpretrt.api_docs import offline_docs_app
from interpretrt.carracing.rollout import PolicyOutputError, ReportingSlot, rollout
from interpretrt.carracing.start import StartConfig
from interpretrt.carracing.suite import evaluate, evaluate_artifact, results_table, summarise
from interpretrt.carracing.suite_conditions import TRACK_SEED_LIMIT, suite_runs
from interpretrt.http_errors import install_error_handlers
from interpretrt.simulator.delivery import Courier
from interpretrt.simulator.live import drive
from interpretrt.simulator.policies import (
    UnknownTeacher,
    artifacts_supported,
    teacher_policy,
)
from interpretrt.simulator.protocol import PROTOCOL_VERSION
from interpretrt.simulator.rollout_stream import MEDIA_TYPE, StepCallback, stream_lines
from interpretrt.simulator.schemas import EvaluationRequest, PolicySpec, RolloutRequest
from interpretrt.simulator.session import SessionRegistry
from interpretrt.simulator.settings import SimulatorSettings
from interpretrt.simulator.sinks import DemonstrationSink, DirectorySink, UnknownDemonstration
from interpretrt.simulator.tracks import track_geometry_of


def unprocessable(field: tuple[str, ...], message: str) -> RequestValidationError:
    """A 422 like FastAPI's own validation errors, naming `field`."""
    return RequestValidationError([{"loc": list(field), "msg": message, "type": "value_error"}])


def _settings(request: Request) -> SimulatorSettings:
    return request.app.state.settings


def _sink(request: Request) -> DemonstrationSink:
    return request.app.state.sink


SettingsDep = Annotated[SimulatorSettings, Depends(_settings)]
SinkDep = Annotated[DemonstrationSink, Depends(_sink)]
TrackSeed = Annotated[int, Path(ge=0, le=TRACK_SEED_LIMIT, description="The track's seed.")]


def create_app(
    settings: SimulatorSettings | None = None, sink: DemonstrationSink | None = None
) -> FastAPI:
    """The application; `sink` defaults to a `DirectorySink` on the settings' folder."""
    settings = settings or SimulatorSettings()
    sink = sink or DirectorySink(settings.demonstrations_dir)
    courier = Courier(settings.demonstrations_dir, sink, grace_s=settings.delivery_grace_s,
                      interval_s=settings.delivery_interval_s)

    @asynccontextmanager
    async def lifespan(_: FastAPI) -> AsyncIterator[None]:
        courier.start()  # delivers at once what a crashed predecessor held
        yield
        courier.stop()

    # The docs pages' scripts come from the app itself (interpretrt.api_docs), never a CDN.
    app = offline_docs_app(title="InterPReT simulator", version="1", lifespan=lifespan,
                           docs_url="/docs", redoc_url="/redoc", assets_url="/docs-assets")
    app.state.settings = settings
    app.state.sink = sink
    app.state.courier = courier
    app.state.sessions = SessionRegistry()
    install_error_handlers(app, service="simulator", docs_path="/docs")

    @app.get("/health")
    def health() -> dict[str, Any]:
        return {"status": "ok", "protocol": PROTOCOL_VERSION, "artifacts": artifacts_supported()}

    @app.websocket("/v1/drive")
    async def drive_socket(websocket: WebSocket) -> None:
        await drive(websocket, app.state.sessions, app.state.sink, app.state.courier)

    @app.get("/v1/tracks/{seed}")
    def track(seed: TrackSeed) -> dict[str, Any]:
        return track_geometry_of(seed)

    @app.get("/v1/sessions/{session_id}")
    def session(session_id: str) -> dict[str, Any]:
        record = app.state.sessions.get(session_id)
        if record is None:
            raise HTTPException(404, f"no session {session_id!r} (sessions are kept in memory)")
        return record.to_dict()

    @app.get("/v1/demonstrations/{demonstration_id}")
    def demonstration(demonstration_id: str, sink: SinkDep) -> Response:
        try:
            data = sink.load(demonstration_id)
        except UnknownDemonstration:
            raise HTTPException(404, f"no demonstration {demonstration_id!r}") from None
        return Response(data, media_type="application/octet-stream", headers={
            "Content-Disposition": f'attachment; filename="{demonstration_id}.npz"'})

    @app.delete("/v1/demonstrations/{demonstration_id}", status_code=204)
    def release_demonstration(demonstration_id: str) -> Response:
        """Delete a recording: the gateway's word that the store holds it (or never will)."""
        try:
            released = app.state.courier.release(demonstration_id)
        except UnknownDemonstration:
            released = False
        if not released:
            raise HTTPException(404, f"no demonstration {demonstration_id!r}")
        return Response(status_code=204)

    @app.post("/v1/rollouts")
    def make_rollout(body: RolloutRequest) -> dict[str, Any]:
        return _rollout(body)

    @app.post("/v1/rollouts/stream", response_class=StreamingResponse,
              responses={200: {"content": {MEDIA_TYPE: {}}, "description": "NDJSON: a `start` "
                               "line, one `step` line per state, then `result` or `error`"}})
    def stream_rollout(body: RolloutRequest) -> StreamingResponse:
        """The same drive as `POST /v1/rollouts`, streamed as it is computed (see
        `rollout_stream`); the `result` line holds the same trajectory."""
        _check_rollout(body)  # a bad request is a plain 422, before the stream starts
        return StreamingResponse(
            stream_lines(lambda on_step: _rollout(body, on_step), body.max_steps),
            media_type=MEDIA_TYPE, headers={"Cache-Control": "no-store"})

    @app.post("/v1/evaluations")
    def make_evaluation(body: EvaluationRequest, settings: SettingsDep) -> dict[str, Any]:
        return _evaluation(body, settings.evaluation_processes)

    return app


def _check_rollout(body: RolloutRequest) -> None:
    """What can be refused before a drive starts: the start, the teacher's name, artefacts."""
    check_start_fits(body.track_seed, body.start_config(), ("body", "start"))
    if body.policy.teacher is not None:
        _teacher(body.policy)
    else:
        _require_artifacts()


def _rollout(body: RolloutRequest, on_step: StepCallback | None = None) -> dict[str, Any]:
    """Drive once; `on_step` (streaming) hears each state as it is driven."""
    start = body.start_config()
    _check_rollout(body)
    try:
        if body.policy.teacher is not None:
            policy = _teacher(body.policy)
            slot = None if on_step is None else ReportingSlot(on_step)
            try:
                return rollout(policy, body.track_seed, start, body.noise, body.max_steps,
                               noise_seed=body.noise_seed, slot=slot).to_dict()
            finally:
                if slot is not None:
                    slot.close()
        from interpretrt.policy.drives import drive_in_sandbox

        return drive_in_sandbox(body.policy.artifact_bytes(), body.track_seed, start,
                                body.noise, body.noise_seed, body.max_steps,
                                on_step=on_step).to_dict()
    except PolicyOutputError as error:
        raise unprocessable(("body", "policy"), str(error)) from error
    except Exception as error:
        _reraise_policy_error(error)
        raise


def check_start_fits(track_seed: int, start: StartConfig, field: tuple[str, ...]) -> None:
    """Refuse a start the track cannot host (a tile past its end) before any work starts."""
    try:
        start.tile_index(int(track_geometry_of(track_seed)["n_tiles"]))
    except ValueError as error:
        raise unprocessable(field, str(error)) from error


def _evaluation(body: EvaluationRequest, processes: int) -> dict[str, Any]:
    runs = suite_runs(body.train_seed, body.profile)
    began = time.perf_counter()
    try:
        if body.policy.teacher is not None:
            _teacher(body.policy)
            factory = functools.partial(teacher_policy, body.policy.teacher)
            results = evaluate(factory, runs, processes=processes)
        else:
            _require_artifacts()
            results = evaluate_artifact(body.policy.artifact_bytes(), runs, processes=processes)
    except PolicyOutputError as error:
        raise unprocessable(("body", "policy"), str(error)) from error
    except Exception as error:
        _reraise_policy_error(error)
        raise
    return {"train_seed": body.train_seed, "profile": body.profile,
            "seconds": round(time.perf_counter() - began, 3),
            "runs": results_table(results), "summary": summarise(results)}


def _teacher(spec: PolicySpec) -> Any:
    assert spec.teacher is not None
    try:
        return teacher_policy(spec.teacher)
    except UnknownTeacher as error:
        raise unprocessable(("body", "policy", "teacher"), str(error)) from error


def _require_artifacts() -> None:
    if not artifacts_supported():
        raise unprocessable(("body", "policy", "artifact"),
                            "this installation cannot load policy artefacts; send a teacher")


def _reraise_policy_error(error: Exception) -> None:
    """The policy package's own errors (bad artefact, sandbox limits) are the request's fault."""
    try:
        from interpretrt.policy.errors import PolicyError
    except ImportError:
        return
    if isinstance(error, PolicyError):
        raise unprocessable(("body", "policy"), str(error)) from error
