"""``GET /api/v1/summary?days=N``: daily medians and their trends per week."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Query, Response

from gaitwatch.api.deps import CacheDep, SettingsDep, known_query_only
from gaitwatch.api.schemas import Summary
from gaitwatch.storage.summaries import summary

router = APIRouter(tags=["summary"], dependencies=[Depends(known_query_only)])

MAX_DAYS = 366


@router.get("/summary", response_model=Summary, summary="Daily medians and trends")
async def get_summary(
    settings: SettingsDep,
    cache: CacheDep,
    days: Annotated[
        int, Query(ge=1, le=MAX_DAYS, description="how many local days, today included")
    ] = 7,
) -> Any:
    # async: a cached answer costs no thread; a miss is computed by the cache in a thread
    now = settings.now()

    def compute() -> bytes:
        with settings.database.session() as session:
            out: dict[str, Any] = {
                **summary(session=session, days=days, tz=settings.tz, today=now.date()),
                "as_of": now,
            }
        return Summary.model_validate(out).model_dump_json(by_alias=True).encode()

    body = await cache.answer(("summary", days, now.date()), compute)
    return Response(body, media_type="application/json")
