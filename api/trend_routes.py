"""``GET /api/v1/trends?days=N`` (the dashboard's plot data) and
``GET /api/v1/reports/nightly/html?date=YYYY-MM-DD`` (the printable report), both behind
the token.

The trends' baseline is the balance indicator's: the person's measured walks of the
``baseline_weeks`` weeks before the last ``recent_days`` days (see ``/api/v1/balance``).
"""

from __future__ import annotations

import datetime as dt
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query, status
from fastapi.responses import HTMLResponse

from gaitwatch.api.deps import SessionDep, SettingsDep
from gaitwatch.api.report_html import nightly_report_html
from gaitwatch.api.trends import baseline_days_left, trend_data
from gaitwatch.storage import repository

router = APIRouter(tags=["dashboard"])

MAX_DAYS = 366
#: The printable page has its own inline style and no script.
REPORT_CSP = "default-src 'none'; style-src 'unsafe-inline'; img-src data:"


@router.get("/trends", summary="Daily medians, baseline band and flagged nights, for plots")
def get_trends(
    session: SessionDep,
    settings: SettingsDep,
    days: Annotated[
        int, Query(ge=1, le=MAX_DAYS, description="how many local days, today included")
    ] = 56,
) -> dict[str, Any]:
    now = settings.now()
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
    responses={404: {"description": "no report yet (without date)"}},
)
def get_nightly_html(
    session: SessionDep,
    settings: SettingsDep,
    date: Annotated[
        dt.date | None,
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
