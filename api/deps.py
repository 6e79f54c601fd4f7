"""Dependencies of the route handlers: a read session, the bearer-token check, the settings."""

from __future__ import annotations

import hmac
import threading
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass
from datetime import datetime, tzinfo
from typing import Annotated, Any

from fastapi import Depends, HTTPException, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session

from gaitwatch.api.cache import COMPUTE_SESSIONS, ResponseCache
from gaitwatch.storage.db import DEFAULT_POOL_SIZE, Database


@dataclass(frozen=True)
class ApiSettings:
    """What `create_app` was given, kept on ``app.state.settings``."""

    database: Database
    token: str
    tz: tzinfo
    baseline_weeks: int
    recent_days: int
    clock: Callable[[], datetime] | None = None

    def now(self) -> datetime:
        """The current time in the person's zone (from ``clock`` when one was given)."""
        return (self.clock() if self.clock is not None else datetime.now(self.tz)).astimezone(
            self.tz
        )


# The dependencies below are ``async def`` on purpose: they do no I/O, and FastAPI runs a
# plain ``def`` dependency in the request thread pool, one hop (two thread switches under
# the GIL) each. Sync, they were most of a cached answer's cost: a summary request went
# through the pool four times before its handler ran (scripts/load_api.py, issue 19).


def app_settings(request: Request) -> ApiSettings:
    """The settings `create_app` stored (for code that is not a dependency)."""
    return request.app.state.settings  # type: ignore[no-any-return]


async def get_settings(request: Request) -> ApiSettings:
    return app_settings(request)


SettingsDep = Annotated[ApiSettings, Depends(get_settings)]


async def get_session(settings: SettingsDep) -> AsyncIterator[Session]:
    """One read session (one SQLite snapshot) per request.

    Async on purpose: a sync generator dependency costs two more hops through the request
    thread pool (enter, exit) per request. Opening the session does no I/O (it connects on
    the handler's first query, in the handler's thread); closing ends a read transaction.
    """
    with settings.database.session() as session:
        yield session


# At most this many read sessions at once, each holding a pooled connection from the
# handler's first query until it returns (scope="function": before the response is sent);
# the rest wait without a thread. Below the pool size, so no request times out on the pool.
# The cached routes' misses hold up to COMPUTE_SESSIONS more (`gaitwatch.api.cache`).
MAX_SESSIONS = 16
assert MAX_SESSIONS + COMPUTE_SESSIONS + 4 <= DEFAULT_POOL_SIZE
SessionDep = Annotated[
    Session, Depends(get_session, scope="function", max_concurrency=MAX_SESSIONS)
]

_cache_lock = threading.Lock()


async def get_cache(request: Request) -> ResponseCache:
    """The app's `ResponseCache`, made on first use."""
    state = request.app.state
    cache = getattr(state, "response_cache", None)
    if cache is None:
        with _cache_lock:
            cache = getattr(state, "response_cache", None)
            if cache is None:
                cache = ResponseCache(app_settings(request).database.path)
                state.response_cache = cache
    return cache  # type: ignore[no-any-return]


CacheDep = Annotated[ResponseCache, Depends(get_cache)]

_bearer = HTTPBearer(
    auto_error=False,
    description="the token in the daemon's token file ([api] token_file)",
)


async def require_token(
    settings: SettingsDep,
    credentials: Annotated[HTTPAuthorizationCredentials | None, Depends(_bearer)],
) -> None:
    """401 unless ``Authorization: Bearer <token>`` matches, compared in constant time."""
    given = credentials.credentials if credentials is not None else ""
    if credentials is None or not hmac.compare_digest(
        given.encode("utf-8"), settings.token.encode("utf-8")
    ):
        raise HTTPException(
            status_code=status.HTTP_401_UNAUTHORIZED,
            detail="missing or wrong bearer token: send 'Authorization: Bearer <token>' with "
            "the token from the daemon's token file ([api] token_file)",
            headers={"WWW-Authenticate": "Bearer"},
        )


def _query_names(dependant: Any) -> set[str]:
    names = {p.alias for p in dependant.query_params}
    for sub in dependant.dependencies:
        names |= _query_names(sub)
    return names


async def known_query_only(request: Request) -> None:
    """422 for a query parameter the route does not take (``?sinse=``), instead of an answer
    that silently ignores it."""
    route = request.scope.get("route")
    dependant = getattr(route, "dependant", None)
    if dependant is None:
        return
    known = _query_names(dependant)
    unknown = sorted(set(request.query_params) - known)
    if unknown:
        accepted = ", ".join(sorted(known)) or "none"
        raise HTTPException(
            status_code=status.HTTP_422_UNPROCESSABLE_CONTENT,
            detail=f"unknown query parameter(s) {', '.join(map(repr, unknown))}; "
            f"this route takes: {accepted}",
        )
