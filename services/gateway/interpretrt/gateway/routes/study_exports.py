"""The study's exports: every table as CSV or Parquet, and the demonstrations as a Minari
dataset. Experimenter key only; everything here only reads the store, and every file streams.
"""

from __future__ import annotations

from collections.abc import AsyncIterator, Callable

from fastapi import APIRouter, Request
from fastapi.responses import StreamingResponse

from interpretrt.gateway.auth import ExperimenterDep
from interpretrt.gateway.errors import ERROR_RESPONSES
from interpretrt.gateway.export_tables import TABLES, ExportSource, Table, TableName
from interpretrt.gateway.minari_export import dataset_zip_stream
from interpretrt.gateway.path_params import RecordId
from interpretrt.gateway.state import get_state
from interpretrt.gateway.study_reads import study_and_participants
from interpretrt.gateway.table_streams import csv_stream, parquet_stream

router = APIRouter(prefix="/admin", tags=["experimenter"], responses=ERROR_RESPONSES)

PARQUET = "application/vnd.apache.parquet"


def attachment(name: str) -> dict[str, str]:
    return {"Content-Disposition": f'attachment; filename="{name}"'}


async def _table_response(study_id: int, table: str, request: Request, suffix: str,
                          media_type: str,
                          stream: Callable[[Table, ExportSource], AsyncIterator[bytes]],
                          ) -> StreamingResponse:
    state = get_state(request)
    # Read before the response starts, so an unknown study is a 404 and not a broken stream.
    study, participants = await study_and_participants(state, study_id)
    source = ExportSource(state, study, participants)
    return StreamingResponse(stream(TABLES[table], source), media_type=media_type,
                             headers=attachment(f"study-{study_id}-{table}.{suffix}"))


@router.get("/studies/{study_id}/export/{table}.csv",
            responses={200: {"content": {"text/csv": {}}}})
async def export_csv(study_id: RecordId, table: TableName, request: Request,
                     _: ExperimenterDep) -> StreamingResponse:
    """One table of the study as CSV: a header row, then its rows grouped by participant."""
    return await _table_response(study_id, table, request, "csv", "text/csv; charset=utf-8",
                                 csv_stream)


@router.get("/studies/{study_id}/export/{table}.parquet",
            responses={200: {"content": {PARQUET: {}}}})
async def export_parquet(study_id: RecordId, table: TableName, request: Request,
                         _: ExperimenterDep) -> StreamingResponse:
    """One table of the study as Parquet, with the same columns as the CSV, typed."""
    return await _table_response(study_id, table, request, "parquet", PARQUET, parquet_stream)


@router.get("/studies/{study_id}/export/demonstrations.zip",
            responses={200: {"content": {"application/zip": {}}}})
async def export_demonstrations(study_id: RecordId, request: Request, _: ExperimenterDep,
                                used: bool | None = None) -> StreamingResponse:
    """The study's demonstrations as a Minari (arrow format) dataset folder, zipped; `used`
    keeps only the used (true) or set-aside (false) ones."""
    state = get_state(request)
    study, participants = await study_and_participants(state, study_id)
    return StreamingResponse(dataset_zip_stream(state, study, participants, used),
                             media_type="application/zip",
                             headers=attachment(f"study-{study_id}-demonstrations.zip"))
