"""``GET /api/v1/reports/nightly?date=YYYY-MM-DD``: a stored nightly report (latest without
``date``). The API only reads: reports are computed by the daemon each night."""

from __future__ import annotations

import datetime as dt
import re
from typing import Annotated, Any

from fastapi import APIRouter, Depends, HTTPException, Query, status
from pydantic import BeforeValidator

from gaitwatch.api.deps import SessionDep, known_query_only
from gaitwatch.api.schemas import NightlyReport
from gaitwatch.storage import repository

router = APIRouter(prefix="/reports", tags=["reports"], dependencies=[Depends(known_query_only)])

_ISO_DATE = re.compile(r"^\d{4}-\d{2}-\d{2}$")


def _iso_date_text(value: Any) -> Any:
    # pydantic would read '0' as 1970-01-01 (a Unix time); a day is YYYY-MM-DD only
    if isinstance(value, str) and not _ISO_DATE.match(value):
        raise ValueError(f"{value!r} is not a day YYYY-MM-DD, e.g. 2026-12-01")
    return value


#: A local day written YYYY-MM-DD (the query parameters ``date``).
IsoDate = Annotated[dt.date, BeforeValidator(_iso_date_text)]


@router.get(
    "/nightly",
    response_model=NightlyReport,
    summary="The nightly risk report of a day",
    responses={404: {"description": "no report for that day"}},
)
def get_nightly(
    session: SessionDep,
    date: Annotated[
        IsoDate | None, Query(description="local day YYYY-MM-DD; default the latest report")
    ] = None,
) -> NightlyReport:
    if date is None:
        row = repository.latest_nightly_report(session=session)
        if row is None:
            raise HTTPException(
                status.HTTP_404_NOT_FOUND,
                detail="no nightly report yet: the daemon computes one each night at "
                "[reports] nightly_at",
            )
    else:
        row = repository.get_nightly_report(session=session, day=date)
        if row is None:
            raise HTTPException(
                status.HTTP_404_NOT_FOUND,
                detail=f"no nightly report for {date.isoformat()}; reports exist for days "
                "the daemon has seen, up to yesterday",
            )
    return NightlyReport.model_validate_json(row.report_json)
