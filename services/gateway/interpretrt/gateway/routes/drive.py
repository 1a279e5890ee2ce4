"""`/api/v1/drive`: live driving, the simulator's WebSocket proxied behind the participant token.

The gateway authenticates the participant, opens its own connection to the simulator and moves
messages both ways unchanged, with two additions: an `open` without a `track_seed` gets the
study's track, and every demonstration the simulator reports (`saved`, `stopped`) is fetched,
checked and stored for this participant — the reply then carries `stored_demonstration` (the
store's record) — and the simulator's copy is then deleted. A client that drops mid-drive loses
nothing: the gateway stops the simulator session itself and stores what was recorded. Nor does a
gateway that dies mid-drive: its `open` carried a signed owner claim, and the simulator stores
the drive itself under the same key (`interpretrt.simulator.delivery`), so one copy is kept.

Authentication: `Authorization: Bearer <token>`, or `?token=<token>` for browsers (which cannot
set headers on a WebSocket). A refused token gets an `error` message and close code 4401; the
experimenter key gets 4403; a participant already at `max_live_drives` open sockets gets 4429;
one who starts driving while already driving on another socket gets 4409
(`interpretrt.gateway.driving_now`).
Which frames the gateway answers itself (binary frames, tracks the study does not drive on) is
`interpretrt.gateway.drive_messages`; recordings of practice tracks are never stored.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
from typing import Any
from urllib.parse import quote

import httpx
from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed

from interpretrt.demonstration import Demonstration
from interpretrt.drive_owner import owner_claim
from interpretrt.gateway.auth import is_experimenter_key, participant_for_token
from interpretrt.gateway.drive_messages import (
    BINARY_FRAME_ERROR,
    is_reply_with_recording,
    read_reply,
    ready_track,
    rewrite_open,
)
from interpretrt.gateway.driving_now import CLOSE_DRIVING_ELSEWHERE
from interpretrt.gateway.errors import ApiError, store_failure
from interpretrt.gateway.routes.demonstrations import check_npz, save_demonstration
from interpretrt.gateway.state import GatewayState
from interpretrt.store_api import schemas as store
from interpretrt.store_api.errors import StoreError
from interpretrt.store_api.protocol_schemas import ProtocolStatus

log = logging.getLogger(__name__)
router = APIRouter(tags=["demonstrations"])

CLOSE_UNAUTHORIZED = 4401
CLOSE_FORBIDDEN = 4403
CLOSE_TOO_MANY = 4429
CLOSE_UPSTREAM = 4502


def practice_lap(demonstration: Demonstration) -> dict[str, Any]:
    """Share of the lap covered, average speed over it and steps, from a drive's metrics."""
    metrics = demonstration.metrics or {}
    n_tiles = max(1, int(metrics.get("n_tiles") or 1))
    time_s = float(metrics.get("time_s") or 0.0)
    progress = float(metrics.get("progress") or 0.0)
    return {"progress": min(1.0, int(metrics.get("tiles_covered") or 0) / n_tiles),
            "average_speed": progress / time_s if time_s > 0 else 0.0,
            "steps": len(demonstration)}


def _token(websocket: WebSocket) -> str | None:
    header = websocket.headers.get("authorization", "")
    if header.lower().startswith("bearer "):
        return header[7:].strip() or None
    return websocket.query_params.get("token") or None


async def _authenticate(websocket: WebSocket, state: GatewayState) -> store.Participant | None:
    token = _token(websocket)
    if token is not None and is_experimenter_key(state, token):
        await _refuse(websocket, CLOSE_FORBIDDEN, "forbidden",
                      "live driving belongs to a participant: use a participant token")
        return None
    if token is not None:
        try:
            return await participant_for_token(state, token)
        except ApiError:
            pass  # not a valid token: refused below
        except StoreError as error:
            failure = store_failure(error) or ApiError(503, "unavailable", error.message)
            await _refuse(websocket, CLOSE_UPSTREAM, failure.code, failure.message)
            return None
    await _refuse(websocket, CLOSE_UNAUTHORIZED, "unauthorized",
                  "send a valid participant token ('Authorization: Bearer <token>' or "
                  "'?token=<token>')")
    return None


async def _refuse(websocket: WebSocket, code: int, error: str, message: str) -> None:
    await websocket.accept()
    await websocket.send_json({"type": "error", "code": error, "message": message})
    await websocket.close(code=code)


def _simulator_ws_url(http_url: str) -> str:
    base = http_url.rstrip("/")
    if base.startswith("https://"):
        return "wss://" + base[len("https://"):] + "/v1/drive"
    return "ws://" + base.removeprefix("http://") + "/v1/drive"


@router.websocket("/drive")
async def drive(websocket: WebSocket) -> None:
    state: GatewayState = websocket.app.state.gateway
    participant = await _authenticate(websocket, state)
    if participant is None:
        return
    try:
        state.live_drives.acquire(participant.id)
    except ApiError as refusal:
        await _refuse(websocket, CLOSE_TOO_MANY, refusal.code, refusal.message)
        return
    try:
        await _drive(websocket, state, participant.id)
    finally:
        state.live_drives.release(participant.id)
        state.driving_now.release(participant.id, websocket)


async def _drive(websocket: WebSocket, state: GatewayState, participant_id: int) -> None:
    try:
        upstream = await connect(_simulator_ws_url(state.settings.simulator_url),
                                 open_timeout=10, max_size=2**22)
    except (OSError, TimeoutError, ConnectionClosed) as error:
        await _refuse(websocket, CLOSE_UPSTREAM, "unavailable",
                      f"the simulator does not answer: {error}")
        return
    await websocket.accept()
    relay = _Relay(websocket, upstream, state, participant_id)
    try:
        await relay.run()
    finally:
        await upstream.close()


#: How long the relay waits for the simulator's last replies once the simulator closed its side.
DRAIN_SECONDS = 15.0


class _Relay:
    """One proxied drive: client → simulator and simulator → client, storing demonstrations."""

    def __init__(self, client: WebSocket, upstream: ClientConnection, state: GatewayState,
                 participant_id: int) -> None:
        self.client = client
        self.upstream = upstream
        self.state = state
        self.participant_id = participant_id
        self.stored: set[str] = set()
        self.client_gone = False
        #: The track the session drives on, from the simulator's `ready`.
        self.track_seed: int | None = None
        #: Both relays write to the client: one frame at a time.
        self._client_lock = asyncio.Lock()
        #: The drive ended without the participant's stop (their connection dropped).
        self.interrupted = False
        secret = state.store_settings.token.get_secret_value()
        #: The signed claim each `open` carries: whose drive the simulator records.
        self.owner = lambda practice: owner_claim(secret, participant_id, practice)

    async def run(self) -> None:
        to_sim = asyncio.create_task(self._client_to_simulator())
        to_client = asyncio.create_task(self._simulator_to_client())
        done, pending = await asyncio.wait({to_sim, to_client},
                                           return_when=asyncio.FIRST_COMPLETED)
        if to_sim in done and not self.client_gone:
            # The simulator closed its side (after `stopped`) while the client still talks: let
            # the other relay deliver the replies it has, or the client never sees `stopped`.
            await asyncio.wait({to_client}, timeout=DRAIN_SECONDS)
            done, pending = {t for t in (to_sim, to_client) if t.done()}, \
                {t for t in (to_sim, to_client) if not t.done()}
        for task in pending:
            task.cancel()
        # Only one coroutine may read the simulator's socket: let the cancelled relay finish.
        await asyncio.gather(*pending, return_exceptions=True)
        if self.client_gone:
            # The client dropped: end the simulator session ourselves and keep its recording.
            self.interrupted = True
            await self._stop_upstream()
        for task in done:
            if task.exception() is not None:
                log.warning("drive relay ended with %r", task.exception())
        if not self.client_gone:
            await self._close_client()

    async def _client_to_simulator(self) -> None:
        try:
            while True:
                frame = await self.client.receive()
                if frame["type"] == "websocket.disconnect":
                    self.client_gone = True
                    return
                text = frame.get("text")
                if text is None:  # a binary frame
                    if not await self._send_client(BINARY_FRAME_ERROR):
                        return
                    continue
                forward, refusal = rewrite_open(text, self.state.settings, self.owner)
                if refusal is not None:
                    if not await self._send_client(refusal):
                        return
                    continue
                assert forward is not None
                elsewhere = self.state.driving_now.refusal(self.participant_id, self.client,
                                                           forward)
                if elsewhere is not None:
                    await self._driving_elsewhere(elsewhere)
                    return
                await self.upstream.send(forward)
        except WebSocketDisconnect:
            self.client_gone = True
        except ConnectionClosed:
            return

    async def _driving_elsewhere(self, refusal: str) -> None:
        """Refuse a second drive of the participant; the relay then ends its simulator session
        (which recorded nothing: the frame that would have started it was not forwarded)."""
        await self._send_client(refusal)
        with contextlib.suppress(RuntimeError):
            await self.client.close(code=CLOSE_DRIVING_ELSEWHERE)
        self.client_gone = True

    async def _send_client(self, text: str) -> bool:
        """Send one frame to the client; False once the client is gone."""
        try:
            async with self._client_lock:
                await self.client.send_text(text)
        except (WebSocketDisconnect, RuntimeError):
            self.client_gone = True
            return False
        return True

    async def _simulator_to_client(self) -> None:
        try:
            async for raw in self.upstream:
                if not await self._send_client(await self._with_storage(raw)):
                    return
        except ConnectionClosed:
            return

    async def _with_storage(self, raw: str | bytes) -> str:
        text = raw if isinstance(raw, str) else raw.decode(errors="replace")
        message = read_reply(text)
        track = ready_track(message)
        if track is not None:
            self.track_seed = track
            await self._log("drive_started", track_seed=track,
                            practice=track != self.state.settings.track_seed)
        if not is_reply_with_recording(message):
            return text
        sim_id = message.get("demonstration")
        if isinstance(sim_id, str) and sim_id not in self.stored:
            # Shielded: a relay cancelled because the client left must still finish the write.
            message.update(await asyncio.shield(self._store(sim_id)))
        return json.dumps(message)

    async def _log(self, kind: str, **detail: Any) -> None:
        """Add an event to the participant's log; a log the store cannot take loses no drive."""
        try:
            await self.state.store.add_event(self.participant_id, kind, detail)
        except StoreError as error:
            log.warning("event %s of participant %s not logged: %s", kind,
                        self.participant_id, error)

    async def _store(self, sim_id: str) -> dict[str, Any]:
        self.stored.add(sim_id)
        outcome, final = await self._store_recording(sim_id)
        if final:
            await self._release(sim_id)
        return outcome

    async def _release(self, sim_id: str) -> None:
        """Delete the simulator's copy: the store holds the drive, or never will."""
        try:
            response = await self.state.simulator.delete(
                f"/v1/demonstrations/{quote(sim_id, safe='')}")
            if response.status_code not in (204, 404):
                response.raise_for_status()
        except httpx.HTTPError as error:  # the simulator's sweep stores it (same key) instead
            log.warning("simulator copy of drive %s not deleted: %s", sim_id, error)

    async def _store_recording(self, sim_id: str) -> tuple[dict[str, Any], bool]:
        """The reply's additions, and whether the drive's fate is settled (stored, or never
        to be: then the simulator's copy goes)."""
        study_track = self.state.settings.track_seed
        try:
            protocol = await self.state.store.protocol(self.participant_id)
            response = await self.state.simulator.get(
                f"/v1/demonstrations/{quote(sim_id, safe='')}")
            response.raise_for_status()
            if self.track_seed is not None and self.track_seed != study_track:
                return await self._practice_lap(response.content, protocol), True
            settings = protocol.settings
            record = await save_demonstration(
                self.state, self.participant_id, response.content, interrupted=self.interrupted,
                min_steps=settings.min_demonstration_steps if settings else None,
                drive_key=sim_id)
        except (httpx.HTTPError, ApiError, StoreError) as error:
            log.warning("demonstration %s of participant %s not stored: %s", sim_id,
                        self.participant_id, error)
            # A store that did not answer, or a simulator copy we could not read: the
            # simulator keeps it and stores it itself later. A refusal (quota, a bad drive,
            # teaching over) is final: its copy goes.
            status = error.status if isinstance(error, StoreError | ApiError) else 503
            if isinstance(error, StoreError):
                error = store_failure(error) or ApiError(error.status, error.code, error.message)
            return {"stored_demonstration": None, "store_error": str(error)}, status < 500
        await self._log("drive_stopped", demonstration_id=record.id, steps=record.length,
                        used=record.used, interrupted=self.interrupted)
        return {"stored_demonstration": record.model_dump(mode="json")}, True

    async def _practice_lap(self, npz: bytes, protocol: ProtocolStatus) -> dict[str, Any]:
        """A practice drive is never a demonstration; in the practice stage it is one attempt
        at the gate, measured here from the recording (the client's numbers are not trusted)."""
        not_stored = {"stored_demonstration": None,
                      "store_error": f"this was a practice drive (track {self.track_seed}); "
                                     "practice drives are never stored as demonstrations: "
                                     "drive on the study's track "
                                     f"({self.state.settings.track_seed}) to record one"}
        if protocol.stage != "practice" or self.track_seed is None:
            return not_stored
        lap = practice_lap(check_npz(npz))
        gate = await self.state.store.add_practice_attempt(
            self.participant_id, track_seed=self.track_seed, **lap)
        # Counted as a practice attempt: nothing went wrong, so no `store_error`.
        return {"stored_demonstration": None, "practice": gate.model_dump(mode="json")}

    async def _stop_upstream(self) -> None:
        try:
            # Marked cut off: should this gateway fail to store it, the simulator will.
            await self.upstream.send(json.dumps({"type": "stop", "interrupted": True}))
            async with asyncio.timeout(10):
                async for raw in self.upstream:
                    await self._with_storage(raw)
        except (ConnectionClosed, TimeoutError):
            return

    async def _close_client(self) -> None:
        with contextlib.suppress(RuntimeError):  # already closed by the other side
            await self.client.close()
