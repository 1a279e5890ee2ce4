"""`ChunkSink`: a file that a writer (zipfile, Parquet) writes into and a streaming response
drains, so an export goes out as it is written instead of being built whole in memory."""

from __future__ import annotations


class ChunkSink:
    """A write-only file whose bytes are taken as they come, so a response can stream them:
    `zipfile` falls back to data descriptors without `tell`, and Parquet's writer needs no
    more than `write` and `closed`."""

    def __init__(self) -> None:
        self.chunks: list[bytes] = []
        #: pyarrow wraps a Python file only after checking it is open.
        self.closed = False

    def write(self, data: bytes) -> int:
        self.chunks.append(bytes(data))
        return len(data)

    def flush(self) -> None:
        return None

    def close(self) -> None:
        self.closed = True

    def take(self) -> bytes:
        data, self.chunks = b"".join(self.chunks), []
        return data
