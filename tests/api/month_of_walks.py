"""A month of walks with a known downward trend, for the dashboard, report and metrics tests.

Two walks a day over `DAYS` days up to the day before `NOW`: the walking speed steady
about `SPEED_START` m/s for `STEADY_DAYS` days, then falling `SPEED_STEP` m/s a day (the
stride-time variability rising with it); no walk on `GAP_DAY` (so one day has no point),
one failed walk on the last day; the nightly report of every day is computed and stored
as the daemon does (`catch_up_reports`).
"""

from __future__ import annotations

import importlib.util
import sys
from datetime import date, datetime, time, timedelta
from pathlib import Path
from typing import Any
from zoneinfo import ZoneInfo

import numpy as np

from gaitwatch.storage import repository
from gaitwatch.storage.db import Database
from gaitwatch.storage.reports import catch_up_reports

TZ = ZoneInfo("Europe/Berlin")
NOW = datetime(2026, 12, 10, 12, 0, tzinfo=TZ)
DAYS = 30
SPEED_START = 1.2
STEADY_DAYS = 16
SPEED_STEP = 0.02
LAST_DAY = NOW.date() - timedelta(days=1)
FIRST_DAY = LAST_DAY - timedelta(days=DAYS - 1)
GAP_DAY = LAST_DAY - timedelta(days=9)


def factory() -> Any:
    path = Path(__file__).resolve().parents[1] / "storage" / "episode_factory.py"
    spec = importlib.util.spec_from_file_location("gaitwatch_test_episode_factory", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def speed_on(day: date) -> float:
    """The designed speed of ``day`` (before the walks' own noise)."""
    return SPEED_START - SPEED_STEP * max(0, (day - FIRST_DAY).days - STEADY_DAYS + 1)


def seed_month(database: Database) -> list[date]:
    """Fill ``database``; returns the days with a measured walk, oldest first."""
    make_episode = factory().make_episode
    rng = np.random.default_rng(21)
    walked = []
    with database.session(write=True) as session:
        for d in range(DAYS):
            day = FIRST_DAY + timedelta(days=d)
            if day == GAP_DAY:
                continue
            walked.append(day)
            for hour in (9, 17):
                start = datetime.combine(day, time(hour, 15), tzinfo=TZ)
                # the walks slow down and their stride time grows more variable
                decline = max(0, d - STEADY_DAYS + 1)
                episode = make_episode(
                    rng,
                    start,
                    speed_mps=speed_on(day) + rng.normal(0.0, 0.02),
                    stride_cv_pct=2.5 + 0.1 * decline + rng.normal(0.0, 0.15),
                )
                repository.record_episode(session=session, episode=episode)
        failed = make_episode(
            rng, datetime.combine(LAST_DAY, time(20, 0), tzinfo=TZ), status="failed"
        )
        repository.record_episode(session=session, episode=failed)
        catch_up_reports(session=session, until=LAST_DAY, tz=TZ)
    return walked
