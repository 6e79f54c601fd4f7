"""``GET /api/v1/episodes`` (cursor-paginated, newest first) and ``/api/v1/episodes/{id}``."""

from __future__ import annotations

import base64
import binascii
import re
from datetime import UTC, datetime, tzinfo
from typing import Annotated, Any

from fastapi import APIRouter, Depends, HTTPException, Path, Query, Response, status
from pydantic import AfterValidator, AwareDatetime, BeforeValidator

from gaitwatch.api.deps import CacheDep, SettingsDep, known_query_only
from gaitwatch.api.schemas import EpisodeDetail, EpisodeOut, EpisodePage, StepOut, StrideOut
from gaitwatch.storage import repository
from gaitwatch.storage.models import STEP_FIELDS, STRIDE_FIELDS, Episode
from gaitwatch.storage.schemas import EpisodeStatus
from gaitwatch.storage.types import format_utc, parse_utc

router = APIRouter(prefix="/episodes", tags=["episodes"], dependencies=[Depends(known_query_only)])

MAX_LIMIT = 500
MAX_ID = 2**63 - 1
_ISO_DATETIME = re.compile(r"^\d{4}-\d{2}-\d{2}[Tt ]\d{2}:\d{2}")


def _iso_text(value: Any) -> Any:
    # pydantic would read '0.5' as an epoch time; the API speaks ISO 8601 only
    if isinstance(value, str) and not _ISO_DATETIME.match(value):
        raise ValueError(
            f"{value!r} is not an ISO 8601 date-time; send one with an offset, "
            "e.g. 2026-12-01T08:00:00+01:00"
        )
    return value


def _utc_representable(value: datetime) -> datetime:
    try:
        value.astimezone(UTC)
    except OverflowError:
        raise ValueError(
            f"{value.isoformat()} falls outside the years 1-9999 in UTC; send a later "
            "(or earlier) time, or leave the bound out"
        ) from None
    return value


# An aware ISO 8601 date-time whose UTC time exists (year 1-9999).
IsoDateTime = Annotated[
    AwareDatetime, BeforeValidator(_iso_text), AfterValidator(_utc_representable)
]


def encode_cursor(episode: Episode) -> str:
    """An opaque cursor after ``episode`` (its start and id, base64url)."""
    raw = f"{format_utc(episode.start_utc)}|{episode.id}".encode("ascii")
    return base64.urlsafe_b64encode(raw).decode("ascii").rstrip("=")


def decode_cursor(cursor: str) -> tuple[datetime, int]:
    """The ``(start, id)`` a cursor stands for; ValueError when it is not one of ours."""
    try:
        raw = base64.urlsafe_b64decode(cursor + "=" * (-len(cursor) % 4)).decode("ascii")
        start_text, id_text = raw.split("|")
        if not id_text.isdigit() or not 1 <= int(id_text) <= MAX_ID:
            raise ValueError("the id is not one an episode can have")
        return parse_utc(start_text), int(id_text)
    except (binascii.Error, UnicodeDecodeError, ValueError) as exc:
        raise ValueError(str(exc)) from None


def episode_out(episode: Episode, tz: tzinfo) -> dict[str, Any]:
    return {
        "id": episode.id,
        "camera": episode.camera.name,
        "start": episode.start_utc.astimezone(tz),
        "end": episode.end_utc.astimezone(tz),
        "status": episode.status,
        "reason": episode.reason,
        "quality": episode.quality,
        "gait": episode.gait(),
    }


# Both routes are async and cached like /summary (`gaitwatch.api.cache`): a page is the
# same bytes until the database changes, and a hit costs no thread. The bytes are the
# response model's JSON, as FastAPI wrote them before the cache.


@router.get("", response_model=EpisodePage, summary="Episodes, newest first")
async def list_episodes(
    settings: SettingsDep,
    cache: CacheDep,
    since: Annotated[
        IsoDateTime | None,
        Query(description="only episodes starting at or after this (ISO 8601 with offset)"),
    ] = None,
    until: Annotated[
        IsoDateTime | None,
        Query(description="only episodes starting before this (ISO 8601 with offset)"),
    ] = None,
    limit: Annotated[int, Query(ge=1, le=MAX_LIMIT, description="page size")] = 50,
    cursor: Annotated[
        str | None, Query(max_length=200, description="next_cursor of the previous page")
    ] = None,
    status_: Annotated[
        list[EpisodeStatus] | None,
        Query(
            alias="status",
            description="only episodes of this status (repeat for several), e.g. "
            "status=unmeasurable for the walks whose gait could not be measured",
        ),
    ] = None,
) -> Response:
    if since is not None and until is not None and until < since:
        raise HTTPException(
            status.HTTP_422_UNPROCESSABLE_CONTENT,
            detail=f"until ({until.isoformat()}) is before since ({since.isoformat()})",
        )
    after = None
    if cursor is not None:
        try:
            after = decode_cursor(cursor)
        except ValueError:
            raise HTTPException(
                status.HTTP_422_UNPROCESSABLE_CONTENT,
                detail="cursor is not valid: pass the next_cursor of a previous page unchanged",
            ) from None
    statuses = tuple(status_) if status_ is not None else None

    def compute() -> bytes:
        with settings.database.session() as session:
            rows = repository.list_episodes(
                session=session,
                since=since,
                until=until,
                limit=limit + 1,
                after=after,
                statuses=statuses,
            )
            page, more = rows[:limit], len(rows) > limit
            out = {
                "items": [episode_out(e, settings.tz) for e in page],
                "next_cursor": encode_cursor(page[-1]) if more else None,
            }
            return EpisodePage.model_validate(out).model_dump_json(by_alias=True).encode()

    # aware times hash by their instant, and the answer gives times in the person's zone
    key = ("episodes", since, until, limit, after, statuses)
    return Response(await cache.answer(key, compute), media_type="application/json")


@router.get(
    "/{episode_id}",
    response_model=EpisodeDetail,
    summary="One episode with its per-step and per-stride rows",
    responses={404: {"description": "no episode with this id"}},
)
async def get_episode(
    settings: SettingsDep,
    cache: CacheDep,
    episode_id: Annotated[int, Path(ge=1, le=MAX_ID)],
) -> Response:
    def compute() -> bytes:
        with settings.database.session() as session:
            episode = repository.get_episode(session=session, episode_id=episode_id)
            if episode is None:
                raise HTTPException(
                    status.HTTP_404_NOT_FOUND,
                    detail=f"no episode {episode_id}; list them with GET /api/v1/episodes",
                )
            out = {
                **episode_out(episode, settings.tz),
                "steps": [
                    StepOut(**{k: getattr(s, k) for k in STEP_FIELDS}) for s in episode.step_rows
                ],
                "strides": [
                    StrideOut(**{k: getattr(s, k) for k in STRIDE_FIELDS})
                    for s in episode.stride_rows
                ],
            }
            return EpisodeDetail.model_validate(out).model_dump_json(by_alias=True).encode()

    body = await cache.answer(("episode", episode_id), compute)
    return Response(body, media_type="application/json")


__all__ = ["router", "EpisodeOut"]
