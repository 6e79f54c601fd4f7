"""Retention prunes per-step rows, then whole old days of episodes, and keeps daily summaries."""

from __future__ import annotations

from datetime import date, datetime, time, timedelta
from zoneinfo import ZoneInfo

import numpy as np
import pytest
from episode_factory import make_episode

from gaitwatch.storage import repository
from gaitwatch.storage.db import Database
from gaitwatch.storage.retention import RetentionResult, apply_retention
from gaitwatch.storage.summaries import daily_aggregates, summary


def _fill(db: Database, tz: ZoneInfo, first: date, days: int) -> dict[date, float]:
    """Two episodes a day at a speed that identifies the day; returns the daily median."""
    rng = np.random.default_rng(5)
    speeds = {}
    with db.session(write=True) as session:
        for d in range(days):
            day = first + timedelta(days=d)
            speeds[day] = 0.8 + 0.005 * d
            for hour, delta in ((9, -0.02), (18, 0.02)):
                start = datetime.combine(day, time(hour), tzinfo=tz)
                episode = make_episode(rng, start, speed_mps=speeds[day] + delta)
                repository.record_episode(session=session, episode=episode)
    return speeds


def test_retention_prunes_steps_then_episodes_and_keeps_summaries(
    db: Database, tz: ZoneInfo
) -> None:
    first = date(2026, 10, 1)
    speeds = _fill(db, tz, first, 60)
    now = datetime.combine(first + timedelta(days=60), time(3), tzinfo=tz)
    with db.session() as session:
        before = {
            a.day: a.medians
            for a in daily_aggregates(
                session=session, first=first, last=first + timedelta(59), tz=tz
            )
        }
        steps_before = repository.count_rows(session=session)["steps"]
    with db.session(write=True) as session:
        result = apply_retention(
            session=session, now=now, tz=tz, retention_days=40, steps_retention_days=10
        )
    # Episodes that started more than 10 days ago lose their steps: days 0..49 of 60.
    assert result.episodes_deleted == 2 * 20  # days 0..19: whole days before now - 40 days
    assert result.summaries_written == 20
    with db.session() as session:
        counts = repository.count_rows(session=session)
        assert counts["episodes"] == 2 * 40
        assert counts["daily_summaries"] == 20
        kept = repository.list_episodes(session=session, limit=500)
        recent = [e for e in kept if e.start_utc >= now - timedelta(days=10)]
        assert len(recent) == 2 * 10
        assert counts["steps"] == sum(e.steps for e in recent)
        assert result.steps_deleted == steps_before - counts["steps"]
        assert counts["strides"] == sum(e.strides for e in recent)
        old = repository.get_episode(session=session, episode_id=kept[-1].id)
        assert old is not None and old.step_rows == [] and old.speed_mps is not None
        # The deleted days still have their medians, from the stored summaries.
        after = daily_aggregates(session=session, first=first, last=first + timedelta(59), tz=tz)
        assert [a.source for a in after] == ["summary"] * 20 + ["episodes"] * 40
        for agg in after:
            assert agg.medians == pytest.approx(before[agg.day])
            assert agg.medians["speed_mps"] == pytest.approx(speeds[agg.day])
        served = summary(session=session, days=60, tz=tz, today=first + timedelta(59))
        assert served["days"][0]["medians"]["speed_mps"] == pytest.approx(0.8)
        assert served["trends"]["speed_mps"]["slope_per_week"] == pytest.approx(0.035)
    # A second pass has nothing left to do.
    with db.session(write=True) as session:
        again = apply_retention(session=session, now=now, tz=tz, retention_days=40)
    assert again == RetentionResult(0, 0, 0, 0)


def test_retention_refuses_periods_the_reports_cannot_live_with(db: Database, tz: ZoneInfo) -> None:
    now = datetime(2026, 12, 1, tzinfo=tz)
    with db.session(write=True) as session:
        with pytest.raises(ValueError, match="retention_days >= 35"):
            apply_retention(session=session, now=now, tz=tz, retention_days=7)
        with pytest.raises(ValueError, match="between 1 and retention_days"):
            apply_retention(
                session=session, now=now, tz=tz, retention_days=40, steps_retention_days=90
            )
