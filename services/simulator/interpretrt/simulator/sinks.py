"""Where demonstrations recorded by live sessions go.

Holds the `DemonstrationSink` interface (two methods: `save` a demonstration and get its id back,
`load` the npz bytes of an id) and `DirectorySink`, the default, which writes
`Demonstration.to_npz()` files into a folder. The session store plugs in its own sink later.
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


@runtime_checkable
class DemonstrationSink(Protocol):
    """Keeps demonstrations; ids are opaque strings."""

    def save(self, demonstration: Demonstration) -> str:
        """Store the demonstration and return its id."""
        ...

    def load(self, demonstration_id: str) -> bytes:
        """The npz bytes of a stored demonstration; `UnknownDemonstration` if there is none."""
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
        # Ids are checked against their shape before touching the disk: no path tricks.
        if not _ID_PATTERN.match(demonstration_id):
            raise UnknownDemonstration(demonstration_id)
        path = self.directory / f"{demonstration_id}.npz"
        try:
            return path.read_bytes()
        except FileNotFoundError:
            raise UnknownDemonstration(demonstration_id) from None
