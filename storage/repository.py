"""Keyword-only functions that read and write the tables; callers bring the session.

Writers (the daemon, one process):

- ``record_episode(*, session, episode: EpisodeCreate) -> int`` — the episode, its steps
  and its strides in ONE transaction, committed before it returns (a crash leaves all of
  it or none).
- ``update_episode(*, session, episode_id, episode) -> int`` — what became of an episode
  first stored ``processing``: its status, reason, gait, steps and strides replaced in one
  transaction.
- ``interrupt_processing(*, session, reason) -> int`` — at start-up, the episodes a
  stopped daemon left ``processing`` become ``interrupted``.
- ``save_daily_summary(...)``, ``save_nightly_report(...)`` — upserts (used by
  `gaitwatch.storage.reports`).

Readers (the API, the report command):

- ``get_episode(*, session, episode_id)``, ``list_episodes(*, session, since, until,
  limit, after)`` (keyset pagination, newest first), ``measured_episodes(*, session,
  start, end)``, ``episode_count(...)``, ``get_nightly_report(*, session, day)``,
  ``latest_nightly_report(*, session)``, ``get_daily_summaries(*, session, first, last)``.
"""

from __future__ import annotations

import logging
from collections.abc import Sequence
from datetime import UTC, date, datetime
from typing import Any

from sqlalchemy import and_, func, or_, select, update
from sqlalchemy.dialects.sqlite import insert
from sqlalchemy.orm import Session, selectinload

from gaitwatch.storage.models import (
    GAIT_KEYS,
    MAIN_PARAMETERS,
    Camera,
    DailySummary,
    Episode,
    NightlyReportRow,
    Step,
    Stride,
)
from gaitwatch.storage.schemas import EpisodeCreate

logger = logging.getLogger(__name__)


def _camera_id(*, session: Session, name: str) -> int:
    # The INSERT comes first on purpose: the transaction's first statement is then a write,
    # so it takes SQLite's write lock (waiting on the busy timeout) instead of starting a
    # read snapshot that a concurrent commit could invalidate.
    session.execute(
        insert(Camera)
        .values(name=name, created_at=datetime.now(UTC))
        .on_conflict_do_nothing(index_elements=["name"])
    )
    camera_id: int = session.execute(select(Camera.id).where(Camera.name == name)).scalar_one()
    return camera_id


def record_episode(*, session: Session, episode: EpisodeCreate) -> int:
    """Store one episode with its steps and strides atomically; return its id.

    Commits the session (one transaction for the whole episode). On any error the
    transaction is rolled back and nothing of the episode remains.
    """
    try:
        camera_id = _camera_id(session=session, name=episode.camera)
        row = Episode(
            camera_id=camera_id,
            start_utc=episode.start,
            end_utc=episode.end,
            status=episode.status,
            reason=episode.reason,
            created_at=datetime.now(UTC),
            **{key: episode.gait.get(key) for key in GAIT_KEYS},
        )
        row.step_rows = [Step(**step) for step in episode.steps]
        row.stride_rows = [Stride(**stride) for stride in episode.strides]
        session.add(row)
        session.flush()
        episode_id: int = row.id
        session.commit()
    except BaseException:
        session.rollback()
        raise
    logger.debug("episode %d recorded (%s, %s)", episode_id, episode.camera, episode.status)
    return episode_id


def update_episode(*, session: Session, episode_id: int, episode: EpisodeCreate) -> int:
    """Replace what is known of episode ``episode_id`` (stored ``processing`` when it was
    queued) by ``episode``: status, reason, end, gait, steps and strides; return its id.

    Commits, one transaction. When the row is gone (a database file replaced meanwhile),
    the episode is recorded as a new row and that id is returned.
    """
    try:
        _camera_id(session=session, name=episode.camera)  # takes the write lock first
        row = session.get(Episode, episode_id, options=[selectinload(Episode.step_rows)])
        if row is None or row.camera.name != episode.camera or row.start_utc != episode.start:
            session.rollback()
            logger.warning("episode row %d is not there any more: recorded anew", episode_id)
            return record_episode(session=session, episode=episode)
        row.end_utc = episode.end
        row.status = episode.status
        row.reason = episode.reason
        for key in GAIT_KEYS:
            setattr(row, key, episode.gait.get(key))
        row.step_rows = [Step(**step) for step in episode.steps]
        row.stride_rows = [Stride(**stride) for stride in episode.strides]
        session.flush()
        session.commit()
    except BaseException:
        session.rollback()
        raise
    logger.debug("episode %d updated (%s, %s)", episode_id, episode.camera, episode.status)
    return episode_id


def interrupt_processing(*, session: Session, reason: str) -> int:
    """Mark every ``processing`` episode ``interrupted`` with ``reason``; return how many.

    Does not commit. Called once at start-up, before anything is queued: a row still
    ``processing`` then belongs to a daemon that stopped before measuring it.
    """
    result = session.execute(
        update(Episode)
        .where(Episode.status == "processing")
        .values(status="interrupted", reason=reason)
        .execution_options(synchronize_session=False)
    )
    return int(result.rowcount or 0)  # type: ignore[attr-defined]


def get_episode(*, session: Session, episode_id: int) -> Episode | None:
    """One episode with its camera, steps and strides loaded, or None."""
    return session.execute(
        select(Episode)
        .where(Episode.id == episode_id)
        .options(
            selectinload(Episode.camera),
            selectinload(Episode.step_rows),
            selectinload(Episode.stride_rows),
        )
    ).scalar_one_or_none()


def list_episodes(
    *,
    session: Session,
    since: datetime | None = None,
    until: datetime | None = None,
    limit: int = 50,
    after: tuple[datetime, int] | None = None,
    statuses: Sequence[str] | None = None,
) -> list[Episode]:
    """Episodes starting in ``[since, until)``, newest first, at most ``limit``.

    ``after`` is the ``(start, id)`` of the last episode of the previous page (keyset
    pagination: stable while new episodes arrive); ``statuses``: only episodes of these.
    """
    query = select(Episode).options(selectinload(Episode.camera))
    if statuses is not None:
        query = query.where(Episode.status.in_(list(statuses)))
    if since is not None:
        query = query.where(Episode.start_utc >= since)
    if until is not None:
        query = query.where(Episode.start_utc < until)
    if after is not None:
        start, episode_id = after
        query = query.where(
            or_(
                Episode.start_utc < start,
                and_(Episode.start_utc == start, Episode.id < episode_id),
            )
        )
    query = query.order_by(Episode.start_utc.desc(), Episode.id.desc()).limit(limit)
    return list(session.execute(query).scalars())


def episodes_between(
    *, session: Session, start: datetime, end: datetime, statuses: Sequence[str] | None = None
) -> list[Episode]:
    """Episodes starting in ``[start, end)``, oldest first, optionally of some statuses."""
    query = select(Episode).where(Episode.start_utc >= start, Episode.start_utc < end)
    if statuses is not None:
        query = query.where(Episode.status.in_(list(statuses)))
    return list(session.execute(query.order_by(Episode.start_utc, Episode.id)).scalars())


def measured_gait(*, session: Session, start: datetime, end: datetime) -> list[dict[str, Any]]:
    """The ``gait`` objects of measured episodes starting in ``[start, end)``, oldest first."""
    # Only the gait columns, not ORM objects: the balance route reads weeks of episodes
    # per request, and building objects (with their times) was most of its cost.
    columns = [getattr(Episode, key) for key in GAIT_KEYS]
    rows = session.execute(
        select(*columns)
        .where(Episode.start_utc >= start, Episode.start_utc < end, Episode.status == "measured")
        .order_by(Episode.start_utc, Episode.id)
    )
    return [dict(zip(GAIT_KEYS, row, strict=True)) for row in rows]


def first_episode_start(*, session: Session) -> datetime | None:
    """When the oldest stored episode started, or None when there is none."""
    return session.execute(select(func.min(Episode.start_utc))).scalar_one_or_none()


def count_rows(*, session: Session) -> dict[str, int]:
    """Row counts of the data tables (for tests, retention logs and diagnostics)."""
    return {
        model.__tablename__: session.execute(select(func.count()).select_from(model)).scalar_one()
        for model in (Camera, Episode, Step, Stride, DailySummary, NightlyReportRow)
    }


def save_daily_summary(
    *,
    session: Session,
    day: date,
    timezone: str,
    episodes: int,
    measured: int,
    walking_s: float | None,
    distance_m: float | None,
    medians: dict[str, float | None],
) -> None:
    """Insert or replace the daily summary of ``day`` (does not commit)."""
    values = {
        "day": day,
        "timezone": timezone,
        "episodes": episodes,
        "measured": measured,
        "walking_s": walking_s,
        "distance_m": distance_m,
        "computed_at": datetime.now(UTC),
        **{key: medians.get(key) for key in MAIN_PARAMETERS},
    }
    statement = insert(DailySummary).values(**values)
    session.execute(
        statement.on_conflict_do_update(
            index_elements=["day"], set_={k: v for k, v in values.items() if k != "day"}
        )
    )


def get_daily_summaries(*, session: Session, first: date, last: date) -> dict[date, DailySummary]:
    """Stored daily summaries of the days ``first..last`` (inclusive), by day."""
    rows = session.execute(
        select(DailySummary).where(DailySummary.day >= first, DailySummary.day <= last)
    ).scalars()
    return {row.day: row for row in rows}


def save_nightly_report(*, session: Session, day: date, timezone: str, report_json: str) -> None:
    """Insert or replace the nightly report of ``day`` (does not commit)."""
    values = {
        "day": day,
        "timezone": timezone,
        "report_json": report_json,
        "computed_at": datetime.now(UTC),
    }
    session.execute(
        insert(NightlyReportRow)
        .values(**values)
        .on_conflict_do_update(
            index_elements=["day"], set_={k: v for k, v in values.items() if k != "day"}
        )
    )


def get_nightly_report(*, session: Session, day: date) -> NightlyReportRow | None:
    """The stored report of ``day``, or None."""
    return session.get(NightlyReportRow, day)


def latest_nightly_report(*, session: Session) -> NightlyReportRow | None:
    """The stored report of the latest day, or None when there is none."""
    return session.execute(
        select(NightlyReportRow).order_by(NightlyReportRow.day.desc()).limit(1)
    ).scalar_one_or_none()


def report_days(*, session: Session, first: date, last: date) -> set[date]:
    """The days in ``first..last`` (inclusive) that have a stored report."""
    return set(
        session.execute(
            select(NightlyReportRow.day).where(
                NightlyReportRow.day >= first, NightlyReportRow.day <= last
            )
        ).scalars()
    )
