"""Retention: per-step and per-stride rows, then whole episodes, are deleted once old;
daily summaries and nightly reports are kept (they are small and hold only medians).

``apply_retention(*, session, now, tz, retention_days, steps_retention_days=None)`` is what
the daemon's nightly cleanup calls (``[storage] retention_days``). Before an episode is
deleted, the daily summary of its day is written, so `/api/v1/summary` and the reports
still see that day. Episodes must outlive the report's baseline window, hence the minimum.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from datetime import datetime, timedelta, tzinfo
from typing import Any, cast

from sqlalchemy import CursorResult, Delete, delete, select
from sqlalchemy.orm import Session

from gaitwatch.storage import repository
from gaitwatch.storage.models import Episode, Step, Stride
from gaitwatch.storage.summaries import day_bounds, local_day, store_daily_summaries

logger = logging.getLogger(__name__)

#: Episodes are needed for the 4-week baseline and the 4-week trend of the nightly report.
MIN_EPISODE_RETENTION_DAYS = 35


@dataclass(frozen=True)
class RetentionResult:
    """How many rows one retention pass deleted, and how many summaries it wrote."""

    steps_deleted: int
    strides_deleted: int
    episodes_deleted: int
    summaries_written: int


def _deleted(session: Session, statement: Delete) -> int:
    result = session.execute(statement)
    return int(cast(CursorResult[Any], result).rowcount or 0)


def apply_retention(
    *,
    session: Session,
    now: datetime,
    tz: tzinfo,
    retention_days: int,
    steps_retention_days: int | None = None,
) -> RetentionResult:
    """Prune what is older than the retention periods and commit.

    Parameters
    ----------
    session
        A write session (``database.session(write=True)``).
    now
        The aware current time; episodes that started before ``now - N days`` are old
        (episodes: whole local days before that day).
    tz
        The person's time zone (for the local days of the summaries).
    retention_days
        Episodes older than this are deleted (after their day's summary is stored).
    steps_retention_days
        Per-step and per-stride rows of episodes older than this are deleted; default
        ``retention_days``. Cannot exceed ``retention_days``.
    """
    if retention_days < MIN_EPISODE_RETENTION_DAYS:
        raise ValueError(
            f"retention_days={retention_days} is too short: the nightly report needs "
            f"{MIN_EPISODE_RETENTION_DAYS} days of episodes; set [storage] retention_days "
            f">= {MIN_EPISODE_RETENTION_DAYS}"
        )
    steps_days = retention_days if steps_retention_days is None else steps_retention_days
    if not 1 <= steps_days <= retention_days:
        raise ValueError(
            f"steps_retention_days={steps_days} must be between 1 and retention_days "
            f"({retention_days})"
        )
    steps_cutoff = now - timedelta(days=steps_days)
    # Whole local days go, so that a day is never half in episodes and half in a summary.
    cutoff_day = local_day(now - timedelta(days=retention_days), tz)
    episodes_cutoff, _ = day_bounds(cutoff_day, tz)

    old_ids = select(Episode.id).where(Episode.start_utc < steps_cutoff).scalar_subquery()
    steps = _deleted(session, delete(Step).where(Step.episode_id.in_(old_ids)))
    strides = _deleted(session, delete(Stride).where(Stride.episode_id.in_(old_ids)))

    summaries = 0
    first = repository.first_episode_start(session=session)
    if first is not None and first < episodes_cutoff:
        summaries = store_daily_summaries(
            session=session,
            first=local_day(first, tz),
            last=cutoff_day - timedelta(days=1),
            tz=tz,
        )
    episodes = _deleted(session, delete(Episode).where(Episode.start_utc < episodes_cutoff))
    session.commit()
    result = RetentionResult(
        steps_deleted=steps,
        strides_deleted=strides,
        episodes_deleted=episodes,
        summaries_written=summaries,
    )
    if steps or strides or episodes:
        logger.info(
            "retention deleted %d step, %d stride and %d episode rows (%d summaries kept)",
            result.steps_deleted,
            result.strides_deleted,
            result.episodes_deleted,
            summaries,
        )
    return result
