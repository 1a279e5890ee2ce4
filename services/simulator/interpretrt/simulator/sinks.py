"""Where demonstrations recorded by live sessions go.

Holds the `DemonstrationSink` interface (`save` a demonstration and get its id back, `load` the
npz bytes of an id, `delete` it) and `DirectorySink`, the default, which writes
`Demonstration.to_npz()` files into a folder. A drive that belongs to a participant stays here
only until the session store holds it (`interpretrt.simulator.delivery`); drives of clients that
named no owner stay until someone deletes them.
"""

from __future__ import annotations

import os
import re
import tempfile
import uuid
from pathlib import Path
from typing import Protocol, runtime_checkable

from interpretrt.demonstration import Demonstration

_ID_PATTERN = re.compile(r"^[0-9a-f]{32}$")


class UnknownDemonstration(KeyError):
    """No demonstration has that id."""


def is_recording_id(demonstration_id: str) -> bool:
    """Whether `demonstration_id` has the shape of the ids `DirectorySink` hands out."""
    return bool(_ID_PATTERN.match(demonstration_id))


@runtime_checkable
class DemonstrationSink(Protocol):
    """Keeps demonstrations; ids are opaque strings."""

    def save(self, demonstration: Demonstration) -> str:
        """Store the demonstration and return its id."""
        ...

    def load(self, demonstration_id: str) -> bytes:
        """The npz bytes of a stored demonstration; `UnknownDemonstration` if there is none."""
        ...

    def delete(self, demonstration_id: str) -> bool:
        """Forget a demonstration; False when there was none."""
        ...


class DirectorySink:
    """Writes each demonstration as `<id>.npz` into one folder (created on first use)."""

    def __init__(self, directory: Path | str) -> None:
        self.directory = Path(directory)

    def save(self, demonstration: Demonstration) -> str:
        self.directory.mkdir(parents=True, exist_ok=True)
        demonstration_id = uuid.uuid4().hex
        data = demonstration.to_npz()
        # Write then rename, so that a reader never sees half a file.
        fd, tmp = tempfile.mkstemp(dir=self.directory, suffix=".part")
        try:
            with os.fdopen(fd, "wb") as handle:
                handle.write(data)
            os.replace(tmp, self.directory / f"{demonstration_id}.npz")
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return demonstration_id

    def load(self, demonstration_id: str) -> bytes:
        try:
            return self._path(demonstration_id).read_bytes()
        except FileNotFoundError:
            raise UnknownDemonstration(demonstration_id) from None

    def delete(self, demonstration_id: str) -> bool:
        try:
            self._path(demonstration_id).unlink()
        except FileNotFoundError:
            return False
        return True

    def _path(self, demonstration_id: str) -> Path:
        # Ids are checked against their shape before touching the disk: no path tricks.
        if not is_recording_id(demonstration_id):
            raise UnknownDemonstration(demonstration_id)
        return self.directory / f"{demonstration_id}.npz"
