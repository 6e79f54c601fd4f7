"""The FastAPI application factory: ``create_app(*, database, token, health, tz=None,
baseline_weeks=4, recent_days=7, clock=None) -> FastAPI``.

- ``database``: a `gaitwatch.storage.db.Database`; the API only reads it.
- ``token``: the bearer token every ``/api/`` route requires (see `gaitwatch.api.token`).
- ``health``: a callable returning the ``/health`` body (``status``, ``version``,
  ``cameras: [{name, state, fps}]``, ``queue_depth``, ``workers``), supplied by the daemon.
- ``tz``: the person's time zone for local days and output times (default: the machine's).
- ``baseline_weeks``, ``recent_days``: the windows of ``/api/v1/balance``.
- ``clock``: returns the current aware time (default ``datetime.now``); for tests and demos.

Routes (INTERFACES.md section 6): ``/health``; under ``/api/v1``: ``/episodes``,
``/episodes/{id}``, ``/summary``, ``/balance``, ``/reports/nightly``, ``/trends``,
``/reports/nightly/html``; ``/metrics`` (Prometheus, token); ``/`` the dashboard page. Bad
parameters get 422 with one readable ``detail`` string (and pydantic's ``errors``); unknown
ids 404.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Collection
from datetime import datetime, tzinfo
from importlib.metadata import PackageNotFoundError, version
from typing import Any

from fastapi import APIRouter, Depends, FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse

from gaitwatch.api import metrics, trend_routes
from gaitwatch.api.dashboard import mount_dashboard
from gaitwatch.api.deps import ApiSettings, require_token
from gaitwatch.api.routes import balance, episodes, reports, summary
from gaitwatch.api.routes import health as health_routes
from gaitwatch.api.schemas import ErrorOut
from gaitwatch.storage.db import Database
from gaitwatch.storage.summaries import local_timezone

logger = logging.getLogger(__name__)

API_PREFIX = "/api/v1"


def _version() -> str:
    try:
        return version("gaitwatch")
    except PackageNotFoundError:
        return "0+unknown"


def _message(errors: list[dict[str, Any]]) -> str:
    parts = []
    for err in errors:
        loc = [str(p) for p in err.get("loc", ())]
        where = f"{loc[0]} parameter '{'.'.join(loc[1:])}'" if len(loc) > 1 else ".".join(loc)
        text = str(err.get("msg", "invalid")).removeprefix("Value error, ")
        if err.get("type") == "timezone_aware":
            text += " (ISO 8601 with an offset, e.g. 2026-12-01T08:00:00+01:00; send '+' as %2B)"
        parts.append(f"{where}: {text}")
    return "; ".join(parts) or "invalid request"


#: The Host names a loopback API answers to: a page whose DNS name was rebound to 127.0.0.1
#: sends its own name, and is refused.
LOOPBACK_HOSTS = frozenset({"127.0.0.1", "localhost", "::1"})


def _host_name(value: str) -> str:
    """The name of a Host header, without its port (``[::1]:8765`` -> ``::1``)."""
    if value.startswith("["):
        return value[1 : value.find("]")] if "]" in value else value
    return value.rsplit(":", 1)[0] if value.count(":") == 1 else value


class LoopbackHostOnly:
    """Refuse (400) a request whose Host header is not one of ``allowed`` (DNS rebinding)."""

    def __init__(self, app: Any, allowed: Collection[str]) -> None:
        self.app = app
        self.allowed = frozenset(h.lower() for h in allowed)

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if scope["type"] == "http":
            host = dict(scope.get("headers") or []).get(b"host", b"").decode("latin-1")
            if host and _host_name(host.lower()) not in self.allowed:
                response = JSONResponse(
                    status_code=400,
                    content={
                        "detail": f"Host {host!r} is not this API's: it answers to "
                        f"{', '.join(sorted(self.allowed))} only; open it as "
                        "http://127.0.0.1:<port>/ (or set [api] allow_remote = true)"
                    },
                )
                await response(scope, receive, send)
                return
        await self.app(scope, receive, send)


async def _validation_error(request: Request, exc: Exception) -> JSONResponse:
    assert isinstance(exc, RequestValidationError)
    errors = [{k: v for k, v in e.items() if k != "ctx" and k != "url"} for e in exc.errors()]
    return JSONResponse(
        status_code=422,
        content=jsonable_encoder({"detail": _message(errors), "errors": errors}),
    )


def create_app(
    *,
    database: Database,
    token: str,
    health: Callable[[], dict[str, Any]],
    tz: tzinfo | None = None,
    baseline_weeks: int = 4,
    recent_days: int = 7,
    clock: Callable[[], datetime] | None = None,
    allowed_hosts: Collection[str] | None = LOOPBACK_HOSTS,
) -> FastAPI:
    """The REST API over ``database``, guarded by ``token``; see the module docstring.

    ``allowed_hosts``: the Host names answered (None: any, for ``[api] allow_remote``).
    The OpenAPI schema is served behind the token; the interactive docs are off.
    """
    if len(token) < 16:
        raise ValueError("the API token must have at least 16 characters; use load_or_create_token")
    app = FastAPI(
        title="gaitwatch",
        version=_version(),
        description="Gait parameters measured at home; JSON only, never an image.",
        # the schema maps the API for whoever asks: behind the token; no docs pages
        openapi_url=None,
        docs_url=None,
        redoc_url=None,
    )
    app.state.settings = ApiSettings(
        database=database,
        token=token,
        tz=tz or local_timezone(),
        baseline_weeks=baseline_weeks,
        recent_days=recent_days,
        clock=clock,
    )
    app.state.health = health
    app.add_exception_handler(RequestValidationError, _validation_error)

    errors: dict[int | str, dict[str, Any]] = {
        401: {"model": ErrorOut, "description": "missing or wrong bearer token"},
        422: {"model": ErrorOut, "description": "bad parameters"},
    }
    api = APIRouter(prefix=API_PREFIX, dependencies=[Depends(require_token)], responses=errors)
    for module in (episodes, summary, balance, reports, trend_routes):
        api.include_router(module.router)
    app.include_router(health_routes.router)
    app.include_router(api)
    # the box's counters (behind the token) and the caregiver's page (no data without it)
    app.state.metrics_registry, requests = metrics.make_registry(health, app.version)
    app.add_middleware(metrics.RequestCounter, counter=requests)
    app.include_router(metrics.router)
    mount_dashboard(app)

    @app.get("/openapi.json", include_in_schema=False, dependencies=[Depends(require_token)])
    def openapi_schema() -> JSONResponse:
        return JSONResponse(app.openapi())

    if allowed_hosts is not None:
        app.add_middleware(LoopbackHostOnly, allowed=allowed_hosts)
    return app
