"""An export table written as it is read: CSV (spreadsheet-safe cells) or Parquet (typed columns).

CSV goes out batch by batch. Parquet collects rows into row groups of up to `ROW_GROUP_ROWS` and
sends each group as soon as it is written (the footer, which indexes the groups, comes last), so
neither format holds the whole study in memory. Parquet is typed by the table's columns: times
are UTC timestamps, JSON fields compact JSON text; a value that does not fit its column's type
(which the store's schemas do not let happen) is left empty rather than failing mid-stream.
"""

from __future__ import annotations

import csv
import io
import json
import math
from collections.abc import AsyncIterator, Iterable
from datetime import datetime
from typing import Any

import anyio
import pyarrow as pa
import pyarrow.parquet as pq

from interpretrt.gateway.export_tables import Column, ColumnKind, ExportSource, Row, Table
from interpretrt.gateway.spreadsheet_cells import cell
from interpretrt.gateway.stream_sink import ChunkSink

#: Rows per Parquet row group: large enough to compress well, small enough to stream.
ROW_GROUP_ROWS = 5000

ARROW_TYPES: dict[ColumnKind, pa.DataType] = {
    "int": pa.int64(), "float": pa.float64(), "bool": pa.bool_(), "text": pa.string(),
    "time": pa.timestamp("us", tz="UTC"), "json": pa.string(),
}


def csv_line(values: Iterable[Any]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow([cell(v) for v in values])
    return buffer.getvalue()


async def csv_stream(table: Table, source: ExportSource) -> AsyncIterator[bytes]:
    yield csv_line(column.name for column in table.columns).encode()
    async for batch in table.rows(source):
        if batch:
            yield "".join(csv_line(row) for row in batch).encode()


def arrow_schema(columns: Iterable[Column]) -> pa.Schema:
    return pa.schema([pa.field(column.name, ARROW_TYPES[column.kind]) for column in columns])


def _typed(kind: ColumnKind, value: Any) -> Any:
    """`value` as its column's type holds it, or None when it does not fit."""
    if value is None:
        return None
    if kind == "json":
        return json.dumps(value, sort_keys=True, separators=(",", ":"))
    if kind == "text":
        return value if isinstance(value, str) else json.dumps(value)
    if kind == "time":
        return value if isinstance(value, datetime) else None
    if kind == "bool":
        return value if isinstance(value, bool) else None
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    if kind == "int":
        return int(value) if float(value).is_integer() else None
    return float(value) if math.isfinite(value) else None


def _record_batch(schema: pa.Schema, columns: tuple[Column, ...], rows: list[Row]) -> pa.Table:
    arrays = [pa.array([_typed(column.kind, row[index]) for row in rows],
                       type=ARROW_TYPES[column.kind])
              for index, column in enumerate(columns)]
    return pa.Table.from_arrays(arrays, schema=schema)


async def parquet_stream(table: Table, source: ExportSource) -> AsyncIterator[bytes]:
    schema = arrow_schema(table.columns)
    sink = ChunkSink()
    writer = pq.ParquetWriter(sink, schema, compression="zstd")

    def write(rows: list[Row]) -> None:
        writer.write_table(_record_batch(schema, table.columns, rows))

    pending: list[Row] = []
    async for batch in table.rows(source):
        pending.extend(batch)
        if len(pending) >= ROW_GROUP_ROWS:
            await anyio.to_thread.run_sync(write, pending)
            pending = []
            yield sink.take()
    if pending:
        await anyio.to_thread.run_sync(write, pending)
    writer.close()
    yield sink.take()
