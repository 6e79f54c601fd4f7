"""``GET /api/v1/balance``: the balance indicator now, its components, thresholds and baseline.

The recent window is the last ``recent_days`` days (default 7) up to now; the baseline is
the person's measured episodes of the ``baseline_weeks`` weeks (default 4) before it.
"""

from __future__ import annotations

from datetime import timedelta
from typing import Any

from fastapi import APIRouter, Depends, HTTPException, Response, status
from sqlalchemy.orm import Session

from gaitwatch.api.deps import ApiSettings, CacheDep, SettingsDep, known_query_only
from gaitwatch.api.schemas import Balance
from gaitwatch.storage import repository
from gaitwatch.storage.reports import to_plain

router = APIRouter(tags=["balance"], dependencies=[Depends(known_query_only)])


@router.get(
    "/balance",
    response_model=Balance,
    summary="Current balance indicator against the personal baseline",
    responses={503: {"description": "the balance indicator is not installed"}},
)
async def get_balance(settings: SettingsDep, cache: CacheDep) -> Any:
    # async: a cached answer costs no thread; a miss is computed by the cache in a thread
    def compute() -> bytes:
        with settings.database.session() as session:
            out = Balance.model_validate(_balance(session, settings))
        return out.model_dump_json(by_alias=True).encode()

    body = await cache.answer("balance", compute)
    return Response(body, media_type="application/json")


def _balance(session: Session, settings: ApiSettings) -> dict[str, Any]:
    try:
        from gaitwatch.tracker.gait.balance import assess_balance
    except ImportError:
        raise HTTPException(
            status.HTTP_503_SERVICE_UNAVAILABLE,
            detail="the balance indicator (gaitwatch.tracker.gait.balance) is not installed",
        ) from None
    now = settings.now()
    recent_start = now - timedelta(days=settings.recent_days)
    baseline_start = recent_start - timedelta(weeks=settings.baseline_weeks)
    recent = repository.measured_gait(session=session, start=recent_start, end=now)
    baseline = repository.measured_gait(session=session, start=baseline_start, end=recent_start)
    assessment = to_plain(assess_balance(recent, baseline).to_dict())
    return {
        **assessment,
        "as_of": now,
        "recent": {"from": recent_start, "to": now, "episodes": len(recent)},
        "baseline_window": {"from": baseline_start, "to": recent_start, "episodes": len(baseline)},
    }
