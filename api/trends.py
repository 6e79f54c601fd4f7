"""The trend data of the dashboard and the printable report: daily medians of the main gait
parameters, the person's baseline band, the flagged nights and the runs outside the band.

Public::

    trend_data(*, session, tz, first, last, baseline_start, baseline_end) -> dict

- ``points``: one per local day in ``first..last`` with a measured walk: the day's median.
- ``baseline``: the median of the measured walks starting in ``[baseline_start,
  baseline_end)`` and their middle half (25th to 75th percentile) as the band, given once
  `MIN_BASELINE_EPISODES` walks measured the parameter (the balance indicator's minimum);
  otherwise None, and ``baseline_window.needed`` says how many walks are still missing.
- ``flagged``: the stored nightly reports of ``first..last`` with a warning or an alert.
- ``outside``: per parameter, the latest days in a row whose median lies beyond the band
  on the worse side, in words ("walking speed 12 % below usual for 5 days").
"""

from __future__ import annotations

import math
from datetime import date, datetime, tzinfo
from typing import Any

import numpy as np
from sqlalchemy.orm import Session

from gaitwatch.api.labels import LABELS, TREND_KEYS
from gaitwatch.storage import repository
from gaitwatch.storage.schemas import NightlyReport
from gaitwatch.storage.summaries import daily_aggregates, median, rounded, timezone_name

#: Walks that must have measured a parameter before its baseline band is drawn (the same
#: minimum as the balance indicator's `MIN_BASELINE_EPISODES`).
MIN_BASELINE_EPISODES = 5
FLAG_SEVERITIES = ("warning", "alert")


def _band(values: list[float]) -> dict[str, Any] | None:
    if len(values) < MIN_BASELINE_EPISODES:
        return None
    low, mid, high = np.percentile(np.asarray(values, np.float64), [25.0, 50.0, 75.0])
    return {
        "median": rounded(float(mid)),
        "low": rounded(float(low)),
        "high": rounded(float(high)),
        "episodes": len(values),
    }


def _flagged(*, session: Session, first: date, last: date) -> list[dict[str, Any]]:
    out = []
    for day in sorted(repository.report_days(session=session, first=first, last=last)):
        row = repository.get_nightly_report(session=session, day=day)
        if row is None:
            continue
        flags = [
            f.model_dump()
            for f in NightlyReport.model_validate_json(row.report_json).flags
            if f.severity in FLAG_SEVERITIES
        ]
        if flags:
            severity = "alert" if any(f["severity"] == "alert" for f in flags) else "warning"
            out.append({"date": day.isoformat(), "severity": severity, "flags": flags})
    return out


def outside_run(
    points: list[dict[str, Any]], band: dict[str, Any] | None, key: str
) -> dict[str, Any] | None:
    """The latest days in a row (days without a walk skipped) beyond the band's worse edge.

    Returns ``{"days", "since", "change_pct", "text"}`` or None when the latest measured
    day is inside the band (or the parameter has no direction or no band).
    """
    label = LABELS[key]
    if band is None or label.better is None or not points:
        return None
    run: list[dict[str, Any]] = []
    for point in reversed(points):
        worse = (
            point["value"] < band["low"]
            if label.better == "higher"
            else (point["value"] > band["high"])
        )
        if not worse:
            break
        run.append(point)
    if not run or not band["median"]:
        return None
    value = median(p["value"] for p in run)
    assert value is not None
    change = 100.0 * (value - band["median"]) / abs(band["median"])
    side = "below" if change < 0 else "above"
    days = len(run)
    return {
        "days": days,
        "since": run[-1]["date"],
        "change_pct": round(change, 1),
        "text": f"{label.label} {abs(change):.0f} % {side} usual for {days} "
        f"day{'s' if days != 1 else ''}",
    }


def trend_data(
    *,
    session: Session,
    tz: tzinfo,
    first: date,
    last: date,
    baseline_start: datetime,
    baseline_end: datetime,
) -> dict[str, Any]:
    """Everything the trend plots draw; see the module docstring."""
    if last < first:
        raise ValueError(f"last ({last}) is before first ({first})")
    days = daily_aggregates(session=session, first=first, last=last, tz=tz)
    baseline = repository.measured_gait(session=session, start=baseline_start, end=baseline_end)
    series = []
    for key in TREND_KEYS:
        label = LABELS[key]
        points = [
            {"date": d.day.isoformat(), "value": rounded(d.medians[key]), "walks": d.measured}
            for d in days
            if d.medians.get(key) is not None
        ]
        values = [float(g[key]) for g in baseline if g.get(key) is not None]
        band = _band(values)
        series.append(
            {
                "key": key,
                "label": label.label,
                "unit": label.unit,
                "digits": label.digits,
                "better": label.better,
                "points": points,
                "baseline": band,
                "outside": outside_run(points, band, key),
            }
        )
    return {
        "from": first.isoformat(),
        "to": last.isoformat(),
        "timezone": timezone_name(tz),
        "days_with_walks": sum(1 for d in days if d.measured > 0),
        "episodes": sum(d.episodes for d in days),
        "series": series,
        "baseline_window": {
            "from": baseline_start.astimezone(tz).isoformat(),
            "to": baseline_end.astimezone(tz).isoformat(),
            "episodes": len(baseline),
            "needed": max(0, MIN_BASELINE_EPISODES - len(baseline)),
        },
        "flagged": _flagged(session=session, first=first, last=last),
    }


def baseline_days_left(
    *, session: Session, now: datetime, baseline_end: datetime, needed: int
) -> int | None:
    """About how many more days until the baseline holds enough walks; None when unknown.

    The baseline only takes walks older than ``baseline_end`` (the recent window is judged
    against it), so a new box waits for its first walks to age past that line, then for
    ``needed`` more at the pace measured so far.
    """
    if needed <= 0:
        return 0
    first = repository.first_episode_start(session=session)
    if first is None:
        return None
    measured = repository.measured_gait(session=session, start=first, end=now)
    span_days = max(1.0, (now - first).total_seconds() / 86400.0)
    rate = len(measured) / span_days
    if rate <= 0:
        return None
    wait = max(0.0, (first - baseline_end).total_seconds() / 86400.0)
    return int(math.ceil(wait + needed / rate))
