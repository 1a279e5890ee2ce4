"""Drives that belong to a participant reach the store even when the gateway does not.

A gateway stores each drive the simulator reports (`saved`, `stopped`) and then releases the
simulator's file (`DELETE /v1/demonstrations/{id}`). Until then the simulator *holds* the
recording: next to `<id>.npz` in the demonstrations folder lies `<id>.owner.json`, saying whose
drive it is. The `Courier` hands held recordings to the store itself:

- at once, when a session loses its peer (the gateway's socket closed without a `stop`: the
  gateway died or the network broke) — the drive's last recording is marked `interrupted`;
- in a sweep every `delivery_interval_s`, for any recording held longer than `delivery_grace_s`
  (a gateway that died between a `saved` and its store call; a store that was down).

Every write carries the recording's id as `drive_key`, so a gateway that did survive and stores
the same drive cannot make a second copy. Once the store holds the drive (or refuses it for good:
the participant was deleted, teaching is over, practice drives are never stored) both files are
deleted: the store is the only copy, and an experimenter's delete there removes the drive. A
store that does not answer leaves the files for the next sweep.
"""

from __future__ import annotations

import json
import logging
import os
import tempfile
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Literal

from interpretrt.demonstration import Demonstration, DemonstrationError
from interpretrt.drive_notes import drive_note
from interpretrt.simulator.owners import DriveOwner
from interpretrt.simulator.sinks import DemonstrationSink, UnknownDemonstration, is_recording_id
from interpretrt.store_api.client import StoreClient, StoreClientSettings
from interpretrt.store_api.errors import StoreError

log = logging.getLogger(__name__)

_SUFFIX = ".owner.json"

Outcome = Literal["stored", "dropped", "retry", "released"]


@dataclass(frozen=True, slots=True)
class Hold:
    """Whose a held recording is, and whether its drive was cut off."""

    participant_id: int
    practice: bool
    interrupted: bool


class Courier:
    """Holds owned recordings and delivers them to the store (see the module docstring)."""

    def __init__(self, directory: Path | str, sink: DemonstrationSink,
                 store: StoreClientSettings | None = None, *, grace_s: float = 60.0,
                 interval_s: float = 15.0) -> None:
        self.directory = Path(directory)
        self.sink = sink
        self.store_settings = store or StoreClientSettings()
        self.grace_s = grace_s
        self.interval_s = interval_s
        self._client: StoreClient | None = None
        self._lock = threading.Lock()
        self._busy: set[str] = set()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    @property
    def secret(self) -> str:
        """What owner claims are signed with (`interpretrt.simulator.owners`)."""
        return self.store_settings.token.get_secret_value()

    # --- holding ------------------------------------------------------------------------------

    def hold(self, demonstration_id: str, owner: DriveOwner, *, interrupted: bool) -> None:
        """Remember whose the saved recording is, until the store has it."""
        hold = Hold(owner.participant_id, owner.practice, interrupted)
        self.directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.directory, suffix=".part")
        try:
            with os.fdopen(fd, "w") as handle:
                json.dump(asdict(hold), handle)
            os.replace(tmp, self._hold_path(demonstration_id))
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise

    def held(self) -> list[str]:
        """The ids of every recording held now, oldest first."""
        paths = [p for p in self.directory.glob(f"*{_SUFFIX}")
                 if is_recording_id(p.name[:-len(_SUFFIX)])]
        return [p.name[:-len(_SUFFIX)] for p in sorted(paths, key=_mtime)]

    def release(self, demonstration_id: str) -> bool:
        """Delete the recording and its hold; False when there was neither."""
        held = self._hold_path(demonstration_id)
        had_hold = held.exists()
        removed = self.sink.delete(demonstration_id)
        held.unlink(missing_ok=True)
        return removed or had_hold

    # --- delivering ---------------------------------------------------------------------------

    def deliver(self, demonstration_ids: list[str]) -> dict[str, Outcome]:
        """Hand each held recording to the store; what became of each."""
        return {i: self._deliver_once(i) for i in demonstration_ids}

    def sweep(self, min_age_s: float | None = None) -> dict[str, Outcome]:
        """Deliver every recording held longer than `min_age_s` (default: the grace)."""
        age = self.grace_s if min_age_s is None else min_age_s
        cutoff = time.time() - age
        due = [i for i in self.held() if _mtime(self._hold_path(i)) <= cutoff]
        return self.deliver(due)

    def start(self) -> None:
        """Sweep in a background thread until `stop()`; the first sweep runs at once, so a
        simulator restarted after a crash delivers what it held."""
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="drive-courier", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=10)
            self._thread = None
        with self._lock:
            client, self._client = self._client, None
        if client is not None:
            client.close()

    def _run(self) -> None:
        while True:
            try:
                self.sweep()
            except Exception:  # a bug of ours must not end the sweeps
                log.exception("the drive courier's sweep failed")
            if self._stop.wait(self.interval_s):
                return

    def _deliver_once(self, demonstration_id: str) -> Outcome:
        with self._lock:
            if demonstration_id in self._busy:
                return "retry"  # another thread is on it
            self._busy.add(demonstration_id)
        try:
            return self._deliver(demonstration_id)
        finally:
            with self._lock:
                self._busy.discard(demonstration_id)

    def _deliver(self, demonstration_id: str) -> Outcome:
        hold = self._read_hold(demonstration_id)
        if hold is None:
            return "released"
        if hold.practice:
            self.release(demonstration_id)  # practice drives are never demonstrations
            return "dropped"
        try:
            npz = self.sink.load(demonstration_id)
            demonstration = Demonstration.from_npz(npz)
        except (UnknownDemonstration, DemonstrationError) as error:
            log.error("held drive %s of participant %s cannot be read (%s); dropped",
                      demonstration_id, hold.participant_id, error)
            self.release(demonstration_id)
            return "dropped"
        store = self._store()
        try:
            status = store.protocol(hold.participant_id)
            settings = status.settings
            note = "" if settings is None else drive_note(
                demonstration, interrupted=hold.interrupted,
                min_steps=settings.min_demonstration_steps)
            record = store.add_demonstration(hold.participant_id, npz, used=not note,
                                             interrupted=hold.interrupted, note=note,
                                             drive_key=demonstration_id)
        except StoreError as error:
            # Not answered, failed, or our token refused (a setting to fix): try again later.
            if error.status >= 500 or error.status == 401:
                log.warning("held drive %s of participant %s not delivered yet: %s",
                            demonstration_id, hold.participant_id, error)
                return "retry"
            log.warning("held drive %s of participant %s refused by the store, dropped: %s",
                        demonstration_id, hold.participant_id, error)
            self.release(demonstration_id)
            return "dropped"
        self._log_event(hold, "drive_stopped", demonstration_id=record.id, steps=record.length,
                        used=record.used, interrupted=hold.interrupted, stored_by="simulator")
        self.release(demonstration_id)
        log.info("held drive %s stored as demonstration %s of participant %s (%d steps)",
                 demonstration_id, record.id, hold.participant_id, record.length)
        return "stored"

    def _log_event(self, hold: Hold, kind: str, **detail: object) -> None:
        try:
            self._store().add_event(hold.participant_id, kind, detail)
        except StoreError as error:  # the drive is stored; a missing log line loses nothing
            log.warning("event %s of participant %s not logged: %s", kind,
                        hold.participant_id, error)

    def _read_hold(self, demonstration_id: str) -> Hold | None:
        try:
            data = json.loads(self._hold_path(demonstration_id).read_text())
            return Hold(int(data["participant_id"]), bool(data["practice"]),
                        bool(data["interrupted"]))
        except FileNotFoundError:
            return None
        except (ValueError, KeyError, TypeError) as error:
            log.error("hold of drive %s is unreadable (%s); the recording is kept unowned",
                      demonstration_id, error)
            self._hold_path(demonstration_id).unlink(missing_ok=True)
            return None

    def _hold_path(self, demonstration_id: str) -> Path:
        if not is_recording_id(demonstration_id):
            raise UnknownDemonstration(demonstration_id)
        return self.directory / f"{demonstration_id}{_SUFFIX}"

    def _store(self) -> StoreClient:
        with self._lock:
            if self._client is None:
                self._client = StoreClient.from_settings(self.store_settings)
            return self._client


def _mtime(path: Path) -> float:
    try:
        return path.stat().st_mtime
    except FileNotFoundError:
        return float("inf")
