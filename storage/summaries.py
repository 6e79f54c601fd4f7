"""Daily medians and trends over local days: what `/api/v1/summary`, the nightly report and
retention share.

A local day is midnight to midnight in the person's time zone (DST-aware with a
``ZoneInfo``); an episode belongs to the day it starts in. A day's figures come from its
episodes while they are stored, and from its stored daily summary once retention has
deleted them.

Public: ``local_timezone()``, ``timezone_name(tz)``, ``day_bounds(day, tz)``,
``local_day(moment, tz)``, ``daily_aggregates(*, session, first, last, tz)``,
``store_daily_summaries(*, session, first, last, tz)``, ``trend_per_week(points)``,
``summary(*, session, days, tz, today=None)``.
"""

from __future__ import annotations

import logging
import math
import os
import statistics
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, date, datetime, time, timedelta, tzinfo
from pathlib import Path
from typing import Any
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

from sqlalchemy.orm import Session

from gaitwatch.storage import repository
from gaitwatch.storage.models import EPISODE_STATUSES, MAIN_PARAMETERS, Episode

logger = logging.getLogger(__name__)

#: Parameters whose slope per week `summary` and the nightly report give.
TREND_PARAMETERS: tuple[str, ...] = (
    "speed_mps",
    "stride_time_cv_pct",
    "cadence_spm",
    "step_length_m",
    "double_support_pct",
)
#: A trend needs at least this many days with measured episodes.
MIN_TREND_DAYS = 4


def local_timezone() -> tzinfo:
    """The machine's time zone as a DST-aware ``ZoneInfo`` when it can be named.

    ``$TZ``, else the zone ``/etc/localtime`` links to, else ``/etc/timezone``, else the
    current fixed UTC offset (correct until the next DST change only).
    """
    candidates: list[str] = []
    if os.environ.get("TZ"):
        candidates.append(os.environ["TZ"].lstrip(":"))
    localtime = Path("/etc/localtime")
    if localtime.is_symlink():
        target = str(localtime.resolve())
        if "zoneinfo/" in target:
            candidates.append(target.split("zoneinfo/", 1)[1])
    try:
        candidates.append(Path("/etc/timezone").read_text().strip())
    except OSError:
        pass
    for name in candidates:
        try:
            return ZoneInfo(name)
        except (ZoneInfoNotFoundError, ValueError):
            continue
    return datetime.now().astimezone().tzinfo or UTC


def timezone_name(tz: tzinfo) -> str:
    """The IANA name of a ``ZoneInfo``, else what ``tzname`` says."""
    key = getattr(tz, "key", None)
    if key:
        return str(key)
    return tz.tzname(datetime.now(UTC)) or str(tz)


def day_bounds(day: date, tz: tzinfo) -> tuple[datetime, datetime]:
    """The UTC instants at which local ``day`` starts and the next day starts."""
    start = datetime.combine(day, time(0), tzinfo=tz).astimezone(UTC)
    end = datetime.combine(day + timedelta(days=1), time(0), tzinfo=tz).astimezone(UTC)
    return start, end


def local_day(moment: datetime, tz: tzinfo) -> date:
    """The local date of an aware instant."""
    return moment.astimezone(tz).date()


def median(values: Iterable[float | int | None]) -> float | None:
    """The median of the non-null values, or None when there is none."""
    present = [float(v) for v in values if v is not None and not math.isnan(float(v))]
    return float(statistics.median(present)) if present else None


def rounded(value: float | None, digits: int = 4) -> float | None:
    """A value rounded for reports, so recomputation gives byte-identical JSON."""
    return None if value is None else round(float(value), digits)


@dataclass
class DayAggregate:
    """One local day's episode counts and medians of `MAIN_PARAMETERS`.

    ``source`` says where the figures come from: ``"episodes"``, ``"summary"`` (episodes
    pruned) or ``"none"`` (no episode that day).
    """

    day: date
    episodes: int = 0
    measured: int = 0
    by_status: dict[str, int] = field(default_factory=dict)
    walking_s: float | None = None
    distance_m: float | None = None
    medians: dict[str, float | None] = field(default_factory=dict)
    source: str = "none"

    def to_dict(self) -> dict[str, Any]:
        return {
            "date": self.day.isoformat(),
            "episodes": self.episodes,
            "measured": self.measured,
            "walking_s": rounded(self.walking_s, 1),
            "distance_m": rounded(self.distance_m, 2),
            "medians": {k: rounded(self.medians.get(k)) for k in MAIN_PARAMETERS},
        }


def _aggregate(day: date, episodes: Sequence[Episode]) -> DayAggregate:
    by_status = dict.fromkeys(EPISODE_STATUSES, 0)
    for episode in episodes:
        by_status[episode.status] += 1
    measured = [e for e in episodes if e.status == "measured"]
    durations = [e.duration_s for e in measured if e.duration_s is not None]
    distances = [e.distance_m for e in measured if e.distance_m is not None]
    return DayAggregate(
        day=day,
        episodes=len(episodes),
        measured=len(measured),
        by_status=by_status,
        walking_s=sum(durations) if durations else None,
        distance_m=sum(distances) if distances else None,
        medians={k: median(getattr(e, k) for e in measured) for k in MAIN_PARAMETERS},
        source="episodes" if episodes else "none",
    )


def daily_aggregates(
    *, session: Session, first: date, last: date, tz: tzinfo
) -> list[DayAggregate]:
    """One `DayAggregate` per local day ``first..last`` (inclusive), oldest first."""
    if last < first:
        return []
    start, _ = day_bounds(first, tz)
    _, end = day_bounds(last, tz)
    grouped: dict[date, list[Episode]] = {}
    for episode in repository.episodes_between(session=session, start=start, end=end):
        grouped.setdefault(local_day(episode.start_utc, tz), []).append(episode)
    stored = repository.get_daily_summaries(session=session, first=first, last=last)
    out: list[DayAggregate] = []
    day = first
    while day <= last:
        if day in grouped:
            out.append(_aggregate(day, grouped[day]))
        elif day in stored:
            row = stored[day]
            out.append(
                DayAggregate(
                    day=day,
                    episodes=row.episodes,
                    measured=row.measured,
                    walking_s=row.walking_s,
                    distance_m=row.distance_m,
                    medians=row.medians(),
                    source="summary",
                )
            )
        else:
            out.append(_aggregate(day, []))
        day += timedelta(days=1)
    return out


def store_daily_summaries(*, session: Session, first: date, last: date, tz: tzinfo) -> int:
    """Write the daily summary of every day ``first..last`` that has episodes (no commit).

    Returns how many were written. Days whose episodes are already gone keep their
    stored summary.
    """
    written = 0
    for agg in daily_aggregates(session=session, first=first, last=last, tz=tz):
        if agg.source != "episodes":
            continue
        repository.save_daily_summary(
            session=session,
            day=agg.day,
            timezone=timezone_name(tz),
            episodes=agg.episodes,
            measured=agg.measured,
            walking_s=agg.walking_s,
            distance_m=agg.distance_m,
            medians=agg.medians,
        )
        written += 1
    return written


def trend_per_week(points: Sequence[tuple[float, float]]) -> dict[str, float | int] | None:
    """Least-squares slope of ``(day number, value)`` points, per week, with its error.

    Returns ``{"slope_per_week", "stderr_per_week", "days"}``, or None with fewer than
    `MIN_TREND_DAYS` points or no spread in days. ``stderr`` is the standard error of the
    slope (needs 3+ points): a slope more than twice its error is unlikely to be noise.
    """
    if len(points) < MIN_TREND_DAYS:
        return None
    xs = [float(x) for x, _ in points]
    ys = [float(y) for _, y in points]
    mx, my = statistics.fmean(xs), statistics.fmean(ys)
    sxx = sum((x - mx) ** 2 for x in xs)
    if sxx == 0:
        return None
    slope = sum((x - mx) * (y - my) for x, y in zip(xs, ys, strict=True)) / sxx
    intercept = my - slope * mx
    ssr = sum((y - (intercept + slope * x)) ** 2 for x, y in zip(xs, ys, strict=True))
    stderr = math.sqrt(ssr / (len(xs) - 2) / sxx)
    return {
        "slope_per_week": round(slope * 7.0, 5),
        "stderr_per_week": round(stderr * 7.0, 5),
        "days": len(xs),
    }


def trends(aggregates: Sequence[DayAggregate]) -> dict[str, dict[str, float | int] | None]:
    """`trend_per_week` of each of `TREND_PARAMETERS` over the days' medians."""
    if not aggregates:
        return dict.fromkeys(TREND_PARAMETERS)
    origin = aggregates[0].day
    out: dict[str, dict[str, float | int] | None] = {}
    for key in TREND_PARAMETERS:
        points = [
            (float((agg.day - origin).days), agg.medians[key])
            for agg in aggregates
            if agg.medians.get(key) is not None
        ]
        out[key] = trend_per_week(points)  # type: ignore[arg-type]
    return out


def summary(
    *, session: Session, days: int, tz: tzinfo, today: date | None = None
) -> dict[str, Any]:
    """Daily medians of the last ``days`` local days (today included) and their trends."""
    if days < 1:
        raise ValueError(f"days must be at least 1, got {days}")
    last = today or datetime.now(tz).date()
    first = last - timedelta(days=days - 1)
    aggregates = daily_aggregates(session=session, first=first, last=last, tz=tz)
    return {
        "from": first,
        "to": last,
        "timezone": timezone_name(tz),
        "days": [agg.to_dict() for agg in aggregates],
        "trends": trends(aggregates),
    }
