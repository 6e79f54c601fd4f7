"""``GET /health``: open (no token), and holding no gait data."""

from __future__ import annotations

import logging
from typing import Any

from fastapi import APIRouter, Depends, Request
from fastapi.responses import JSONResponse

from gaitwatch.api.deps import known_query_only
from gaitwatch.api.schemas import Health

logger = logging.getLogger(__name__)

router = APIRouter(tags=["health"], dependencies=[Depends(known_query_only)])


@router.get("/health", response_model=Health, summary="Daemon liveness (no token needed)")
async def get_health(request: Request) -> Any:
    # async: answered on the event loop, never queued behind the request threads (the
    # daemon's health callback only reads counters)
    try:
        body = Health.model_validate(request.app.state.health())
    except Exception:
        logger.exception("the health callback failed")
        body = Health(
            status="degraded",
            version=request.app.version,
            cameras=[],
            queue_depth=0,
            workers=0,
        )
        return JSONResponse(status_code=503, content=body.model_dump(mode="json"))
    return body
