"""Dependencies of the route handlers: a read session, the bearer-token check, the settings."""

from __future__ import annotations

import hmac
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from datetime import datetime, tzinfo
from typing import Annotated

from fastapi import Depends, HTTPException, Request, status
from fastapi.security import HTTPAuthorizationCredentials, HTTPBearer
from sqlalchemy.orm import Session

from gaitwatch.storage.db import Database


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


def get_settings(request: Request) -> ApiSettings:
    return request.app.state.settings  # type: ignore[no-any-return]


SettingsDep = Annotated[ApiSettings, Depends(get_settings)]


def get_session(settings: SettingsDep) -> Iterator[Session]:
    """One read session (one SQLite snapshot) per request."""
    with settings.database.session() as session:
        yield session


SessionDep = Annotated[Session, Depends(get_session)]

_bearer = HTTPBearer(
    auto_error=False,
    description="the token in the daemon's token file ([api] token_file)",
)


def require_token(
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
