"""The study's analysis from the experimenter page: the tidy input (`analysis.zip`) and the
HTML report that `interpretrt.analysis.run_analysis` writes from it.

The report runs the paper's tests and draws its figures: seconds of CPU, so it runs in a worker
thread, one report at a time per gateway (a second request waits for the first rather than
halving the speed of both on a small machine). pandas, statsmodels and matplotlib are imported
there, on first use, not when the gateway starts.
"""

from __future__ import annotations

import hashlib
import tempfile
from collections import OrderedDict
from pathlib import Path
from typing import Any

import anyio
from fastapi import APIRouter, Request, Response
from fastapi.responses import HTMLResponse

from interpretrt.gateway.analysis_tables import TidyTables, tidy_tables
from interpretrt.gateway.auth import ExperimenterDep
from interpretrt.gateway.errors import ERROR_RESPONSES, ApiError
from interpretrt.gateway.path_params import RecordId
from interpretrt.gateway.routes.study_exports import attachment
from interpretrt.gateway.state import get_state
from interpretrt.gateway.study_reads import study_and_participants
from interpretrt.store_api import schemas as store

router = APIRouter(prefix="/admin", tags=["experimenter"], responses=ERROR_RESPONSES)

_report_slot: anyio.CapacityLimiter | None = None
#: Reports already drawn, by the digest of their input: the same data gives the same report,
#: so asking again (a page refresh) costs nothing until the study's data changes.
_REPORTS: OrderedDict[str, str] = OrderedDict()
REPORTS_KEPT = 8


def _one_report_at_a_time() -> anyio.CapacityLimiter:
    global _report_slot
    if _report_slot is None:  # made on first use, inside the running event loop
        _report_slot = anyio.CapacityLimiter(1)
    return _report_slot


async def _tables(request: Request, study_id: int) -> tuple[store.Study, TidyTables]:
    state = get_state(request)
    study, participants = await study_and_participants(state, study_id)
    return study, await tidy_tables(state, study, participants)


@router.get("/studies/{study_id}/export/analysis.zip",
            responses={200: {"content": {"application/zip": {}}}})
async def export_analysis_input(study_id: RecordId, request: Request,
                                _: ExperimenterDep) -> Response:
    """The analysis input: participants.csv, evaluation_runs.csv and trials.csv, zipped
    (`interpret analyze` reads the zip as it is)."""
    _study, tables = await _tables(request, study_id)
    return Response(tables.zipped(), media_type="application/zip",
                    headers=attachment(f"study-{study_id}-analysis.zip"))


def _report(tables: TidyTables, study: store.Study) -> str:
    from interpretrt.analysis import (
        AnalysisInputError,
        AnalysisOptions,
        load_study_data,
        run_analysis,
    )

    with tempfile.TemporaryDirectory(prefix="interpret-report-") as folder:
        data_dir = tables.write(Path(folder))
        try:
            data = load_study_data(data_dir)
        except AnalysisInputError as error:
            raise ApiError(422, "cannot_analyse", f"the study's data cannot be analysed: "
                           f"{error}", {"file": error.file, "column": error.column}) from None
        result: Any = run_analysis(data, Path(folder) / "report", AnalysisOptions(),
                                   title=f"{study.name}: InterPReT study analysis",
                                   source=f"study {study.id} ({study.name})")
        return Path(result.report).read_text(encoding="utf-8")


@router.get("/studies/{study_id}/report.html", response_class=HTMLResponse,
            responses={200: {"content": {"text/html": {}}}})
async def study_report(study_id: RecordId, request: Request, _: ExperimenterDep) -> HTMLResponse:
    """The paper's analyses (H1-H6, figures) of the study's data so far, as one HTML page."""
    study, tables = await _tables(request, study_id)
    digest = hashlib.sha256(f"{study.id}:{study.name}".encode())
    for name, text in sorted(tables.files().items()):  # not the zip: it holds timestamps
        digest.update(f"\0{name}\0{text}".encode())
    key = digest.hexdigest()
    page = _REPORTS.get(key)
    if page is None:
        page = await anyio.to_thread.run_sync(_report, tables, study,
                                              limiter=_one_report_at_a_time())
        _REPORTS[key] = page
        while len(_REPORTS) > REPORTS_KEPT:
            _REPORTS.popitem(last=False)
    _REPORTS.move_to_end(key)
    return HTMLResponse(page, headers=attachment(f"study-{study_id}-report.html"))
