"""``GET /api/v1/trends?days=N`` (the dashboard's plot data) and
``GET /api/v1/reports/nightly/html?date=YYYY-MM-DD`` (the printable report), both behind
the token.

The trends' baseline is the balance indicator's: the person's measured walks of the
``baseline_weeks`` weeks before the last ``recent_days`` days (see ``/api/v1/balance``).
"""

from __future__ import annotations

import datetime as dt
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query, Response, status
from fastapi.responses import HTMLResponse
from pydantic import TypeAdapter
from sqlalchemy.orm import Session

from gaitwatch.api.deps import ApiSettings, CacheDep, SessionDep, SettingsDep
from gaitwatch.api.report_html import nightly_report_html
from gaitwatch.api.routes.reports import IsoDate
from gaitwatch.api.schemas import ErrorOut
from gaitwatch.api.trends import baseline_days_left, trend_data
from gaitwatch.storage import repository

router = APIRouter(tags=["dashboard"])

MAX_DAYS = 366
#: The printable page has its own inline style and no script.
REPORT_CSP = "default-src 'none'; style-src 'unsafe-inline'; img-src data:"
#: The serialiser FastAPI would use for the handler's ``dict[str, Any]``, so the cached
#: bytes are the ones it sent before the cache.
_TRENDS_JSON = TypeAdapter(dict[str, Any])


def _json_error(description: str) -> dict[str, Any]:
    """An error answer documented as JSON, whatever the route's own media type."""
    return {
        "description": description,
        "content": {"application/json": {"schema": ErrorOut.model_json_schema()}},
    }


@router.get(
    "/trends",
    summary="Daily medians, baseline band and flagged nights, for plots",
    response_model=dict[str, Any],
)
async def get_trends(
    settings: SettingsDep,
    cache: CacheDep,
    days: Annotated[
        int, Query(ge=1, le=MAX_DAYS, description="how many local days, today included")
    ] = 56,
) -> Response:
    # Cached like /summary (tens of milliseconds of work; the windows move with the clock,
    # so an answer lives at most the cache's time-to-live); async: a hit costs no thread.
    now = settings.now()

    def compute() -> bytes:
        with settings.database.session() as session:
            data = trends(session=session, settings=settings, now=now, days=days)
        return _TRENDS_JSON.dump_json(data, by_alias=True)

    body = await cache.answer(("trends", days, now.date()), compute)
    return Response(body, media_type="application/json")


def trends(
    *, session: Session, settings: ApiSettings, now: dt.datetime, days: int
) -> dict[str, Any]:
    """The ``/trends`` answer at ``now`` over the last ``days`` local days."""
    recent_start = now - dt.timedelta(days=settings.recent_days)
    baseline_start = recent_start - dt.timedelta(weeks=settings.baseline_weeks)
    last = now.date()
    data = trend_data(
        session=session,
        tz=settings.tz,
        first=last - dt.timedelta(days=days - 1),
        last=last,
        baseline_start=baseline_start,
        baseline_end=recent_start,
    )
    window = data["baseline_window"]
    window["days_left"] = baseline_days_left(
        session=session, now=now, baseline_end=recent_start, needed=window["needed"]
    )
    return {**data, "as_of": now.isoformat()}


@router.get(
    "/reports/nightly/html",
    response_class=HTMLResponse,
    summary="The printable nightly report of a day (HTML with its trend plots)",
    # its errors are JSON like every route's (the router's would be documented as HTML)
    responses={
        401: _json_error("missing or wrong bearer token"),
        404: _json_error("no report yet (without date)"),
        422: _json_error("bad parameters"),
    },
)
def get_nightly_html(
    session: SessionDep,
    settings: SettingsDep,
    date: Annotated[
        IsoDate | None,
        Query(description="local day YYYY-MM-DD; default the latest stored report"),
    ] = None,
) -> HTMLResponse:
    if date is None:
        row = repository.latest_nightly_report(session=session)
        if row is None:
            raise HTTPException(
                status.HTTP_404_NOT_FOUND,
                detail="no nightly report yet: the daemon computes one each night at "
                "[reports] nightly_at; pass date=YYYY-MM-DD to compute one now",
            )
        date = row.day
    page = nightly_report_html(
        session=session, day=date, tz=settings.tz, baseline_weeks=settings.baseline_weeks
    )
    return HTMLResponse(page, headers={"Content-Security-Policy": REPORT_CSP})
