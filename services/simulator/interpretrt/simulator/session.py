"""One live-driving session: an environment a person steers one step per action message.

Holds `DrivingSession`, which turns checked client requests into protocol replies and records the
(observation, action) pairs of the current episode, and `SessionRegistry`, which remembers, per
session id, which demonstrations a session saved (a client that lost its connection asks there).
It knows nothing about WebSockets: `live.py` moves the messages.
"""

from __future__ import annotations

import threading
import uuid
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from interpretrt.carracing.rollout import STEP_SECONDS, EpisodeSlot
from interpretrt.carracing.start import StartConfig
from interpretrt.demonstration import Demonstration
from interpretrt.simulator.owners import DriveOwner
from interpretrt.simulator.protocol import PROTOCOL_VERSION, OpenRequest, ProtocolError
from interpretrt.simulator.sinks import DemonstrationSink

if TYPE_CHECKING:
    from interpretrt.simulator.delivery import Courier
from interpretrt.simulator.tracks import track_geometry_of

#: Sessions the registry remembers after they closed (oldest forgotten first).
_REMEMBERED_SESSIONS = 1000


@dataclass
class SessionRecord:
    """What the service remembers about a session."""

    session_id: str
    track_seed: int | None = None
    open: bool = True
    demonstrations: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return {"session": self.session_id, "track_seed": self.track_seed,
                "state": "open" if self.open else "closed",
                "demonstrations": list(self.demonstrations)}


class SessionRegistry:
    """Thread-safe map of session id -> `SessionRecord`, bounded."""

    def __init__(self) -> None:
        self._records: OrderedDict[str, SessionRecord] = OrderedDict()
        self._lock = threading.Lock()

    def new(self) -> SessionRecord:
        record = SessionRecord(uuid.uuid4().hex)
        with self._lock:
            self._records[record.session_id] = record
            while len(self._records) > _REMEMBERED_SESSIONS:
                self._records.popitem(last=False)
        return record

    def get(self, session_id: str) -> SessionRecord | None:
        with self._lock:
            return self._records.get(session_id)


class DrivingSession:
    """The state of one connection: its environment, its episode, its recording."""

    def __init__(self, record: SessionRecord, sink: DemonstrationSink,
                 courier: Courier | None = None) -> None:
        self.record = record
        self.sink = sink
        #: Holds the recordings of an owned session until the store has them.
        self.courier = courier
        #: Whose drive this is (from the gateway's signed `owner` claim), or None.
        self.owner: DriveOwner | None = None
        self.slot: EpisodeSlot | None = None
        self.track_seed: int | None = None
        self.start: StartConfig | None = None
        self.done = False
        self.send_observations = False
        self._tiles: list[np.ndarray] = []
        self._indicators: list[np.ndarray] = []
        self._actions: list[np.ndarray] = []
        self._metrics: dict[str, Any] | None = None

    @property
    def recorded_steps(self) -> int:
        return len(self._actions)

    def open(self, request: OpenRequest, owner: DriveOwner | None = None) -> dict[str, Any]:
        """Start the session's first episode; the `ready` reply carries the track once.
        An `owner`'s recordings are held for delivery to the store (`delivery.Courier`)."""
        if self.slot is not None:
            raise ProtocolError("already_open", "this session is open already; send 'action', "
                                "'reset' or 'stop' (one track per session)")
        slot = EpisodeSlot()
        try:
            self._begin(slot, request.track_seed, request.start)
        except ValueError as error:
            slot.close()
            raise ProtocolError("bad_start", str(error), "start") from error
        self.slot = slot
        self.owner = owner
        self.send_observations = request.observations
        self.record.track_seed = request.track_seed
        reply = self._ready()
        reply["track"] = track_geometry_of(request.track_seed)
        return reply

    def act(self, action: tuple[float, float, float]) -> dict[str, Any]:
        """One step with the client's action; the `state` reply."""
        slot = self._require_open()
        if self.done:
            raise ProtocolError("episode_over", "the episode has ended; send 'reset' to drive "
                                "again or 'stop' to finish")
        array = np.asarray(action, dtype=np.float32)
        self._tiles.append(slot.observation["tiles"].copy())
        self._indicators.append(slot.observation["indicators"].copy())
        self._actions.append(array)
        done, info = slot.step(array)
        if done:
            self.done = True
            self._metrics = _plain(slot.episode_metrics(info))
        return self._state()

    def reset(self, start: StartConfig | None, discard: bool) -> list[dict[str, Any]]:
        """Save (unless `discard`) the recording, then restart on the same track."""
        slot = self._require_open()
        replies = []
        saved = None if discard else self.save_recording()
        if saved is not None:
            replies.append(saved)
        self._clear_recording()
        assert self.track_seed is not None
        try:
            self._begin(slot, self.track_seed, start or self.start or StartConfig())
        except ValueError as error:
            # The old episode is gone either way; restart where it began so the session lives.
            assert self.start is not None
            self._begin(slot, self.track_seed, self.start)
            raise ProtocolError("bad_start", str(error), "start") from error
        replies.append(self._ready())
        return replies

    def stop(self, *, interrupted: bool = False) -> dict[str, Any]:
        """Save the recording and close; the `stopped` reply names the demonstration.
        `interrupted`: a gateway stopping for a participant whose connection dropped."""
        saved = self.save_recording(interrupted=interrupted)
        self.close()
        return {"type": "stopped", "session": self.record.session_id,
                "demonstration": None if saved is None else saved["demonstration"],
                "demonstrations": list(self.record.demonstrations)}

    def save_recording(self, *, interrupted: bool = False) -> dict[str, Any] | None:
        """Write the current recording through the sink; the `saved` reply, or None if empty.
        `interrupted`: the drive was cut off (the peer went away without a stop)."""
        if not self._actions or self.track_seed is None or self.start is None:
            return None
        metrics = self._metrics
        if metrics is None and self.slot is not None:
            # Stopped before the episode ended: how far it got (scored as unfinished), so a
            # practice lap or an experimenter can still read its progress and speed.
            metrics = _plain(self.slot.unwrapped.current_metrics())
        demonstration = Demonstration(
            track_seed=self.track_seed, start=self.start, tiles=np.stack(self._tiles),
            indicators=np.stack(self._indicators), actions=np.stack(self._actions),
            source="human", metrics=metrics,
        )
        demonstration_id = self.sink.save(demonstration)
        if self.owner is not None and self.courier is not None:
            self.courier.hold(demonstration_id, self.owner, interrupted=interrupted)
        self.record.demonstrations.append(demonstration_id)
        steps = self.recorded_steps
        self._clear_recording()
        return {"type": "saved", "demonstration": demonstration_id, "steps": steps,
                "metrics": demonstration.metrics}

    def close(self) -> None:
        self.record.open = False
        if self.slot is not None:
            self.slot.close()
            self.slot = None

    def _begin(self, slot: EpisodeSlot, track_seed: int, start: StartConfig) -> None:
        slot.begin(track_seed, start)
        self.track_seed, self.start, self.done = track_seed, start, False
        self._metrics = None

    def _require_open(self) -> EpisodeSlot:
        if self.slot is None:
            raise ProtocolError("not_open", "send 'open' with a track_seed first")
        return self.slot

    def _clear_recording(self) -> None:
        self._tiles.clear()
        self._indicators.clear()
        self._actions.clear()
        self._metrics = None

    def _ready(self) -> dict[str, Any]:
        assert self.start is not None
        return {"type": "ready", "protocol": PROTOCOL_VERSION,
                "session": self.record.session_id, "track_seed": self.track_seed,
                "start": self.start.to_dict(), "dt": STEP_SECONDS,
                "state": self._state()}

    def _state(self) -> dict[str, Any]:
        slot = self._require_open()
        car = slot.unwrapped
        reply: dict[str, Any] = {
            "type": "state", "step": slot.steps, "car": _plain(car.car_pose()),
            "readouts": _plain(car.readouts()), "done": self.done,
            "recorded": self.recorded_steps,
        }
        if self.done:
            reply["episode"] = self._metrics
        if self.send_observations:
            reply["observation"] = {
                "tiles": slot.observation["tiles"].tolist(),
                "indicators": slot.observation["indicators"].tolist(),
            }
        return reply


def _plain(values: dict[str, Any]) -> dict[str, Any]:
    """numpy scalars to Python numbers, for JSON."""
    return {k: (v.item() if isinstance(v, np.generic) else v) for k, v in values.items()}
