"""``GET /api/v1/balance``: the balance indicator now, its components, thresholds and baseline.

The recent window is the last ``recent_days`` days (default 7) up to now; the baseline is
the person's measured episodes of the ``baseline_weeks`` weeks (default 4) before it.
"""

from __future__ import annotations

from datetime import timedelta
from typing import Any

from fastapi import APIRouter, Depends, HTTPException, Response, status

from gaitwatch.api.deps import CacheDep, SessionDep, SettingsDep, known_query_only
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
def get_balance(session: SessionDep, settings: SettingsDep, cache: CacheDep) -> Any:
    body = cache.get("balance")
    if body is None:
        version = cache.version()
        out = Balance.model_validate(_balance(session, settings))
        body = out.model_dump_json(by_alias=True).encode()
        cache.put("balance", body, version)
    return Response(body, media_type="application/json")


def _balance(session: SessionDep, settings: SettingsDep) -> dict[str, Any]:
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
