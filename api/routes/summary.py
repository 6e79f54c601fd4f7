"""``GET /api/v1/summary?days=N``: daily medians and their trends per week."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Query, Response

from gaitwatch.api.deps import CacheDep, SessionDep, SettingsDep, known_query_only
from gaitwatch.api.schemas import Summary
from gaitwatch.storage.summaries import summary

router = APIRouter(tags=["summary"], dependencies=[Depends(known_query_only)])

MAX_DAYS = 366


@router.get("/summary", response_model=Summary, summary="Daily medians and trends")
def get_summary(
    session: SessionDep,
    settings: SettingsDep,
    cache: CacheDep,
    days: Annotated[
        int, Query(ge=1, le=MAX_DAYS, description="how many local days, today included")
    ] = 7,
) -> Any:
    now = settings.now()
    key = ("summary", days, now.date())
    body = cache.get(key)
    if body is None:
        version = cache.version()
        out: dict[str, Any] = {
            **summary(session=session, days=days, tz=settings.tz, today=now.date()),
            "as_of": now,
        }
        body = Summary.model_validate(out).model_dump_json(by_alias=True).encode()
        cache.put(key, body, version)
    return Response(body, media_type="application/json")
