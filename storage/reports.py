"""The nightly risk report: one local day's walks, medians, balance indicator, change
against the personal baseline, trends and plain-language flags; stored as JSON.

Public::

    compute_nightly_report(*, session, day: date, tz, baseline_weeks=4, store=True)
        -> NightlyReport
    catch_up_reports(*, session, until: date, tz, baseline_weeks=4, max_days=90)
        -> list[date]
    load_report(*, session, day) -> NightlyReport | None

Run both in a write session (``database.session(write=True)``). The daemon calls
``catch_up_reports(until=yesterday)`` at ``[reports] nightly_at`` and at start-up, which
computes every missing day since the first episode (nights missed while the box was off
included). Computing a day reads only episodes up to the end of that day, and its JSON
holds no computation time, so recomputing it from the same episodes gives the same bytes.

The baseline is the person's measured episodes of the ``baseline_weeks`` weeks before the
day (their median, as the personal balance indicator asks); the balance indicator is
``gaitwatch.tracker.gait.balance.assess_balance(recent, baseline)`` with ``recent`` the
day's measured episodes.

Flag thresholds, and why:

- daily median speed below 0.8 m/s on 3 or more of the last 7 days: below 0.8 m/s
  older adults have markedly lower survival and higher fall risk (Studenski et al., JAMA
  2011; Abellan van Kan et al., J Nutr Health Aging 2009).
- speed at least 0.10 m/s below the baseline: a substantial meaningful change (Perera et
  al., J Am Geriatr Soc 2006).
- a falling speed trend: slope of the daily medians over the last 4 weeks at least
  0.02 m/s per week downwards and more than twice its standard error.
- stride-time CV up 30 % or more on the baseline: stride-time variability predicts falls
  (Hausdorff et al., Arch Phys Med Rehabil 2001).
- double support up 5 percentage points or more on the baseline (Verghese et al., J Am
  Geriatr Soc 2009: longer double support with fall risk).
- step asymmetry at 10 % or more and 5 points above the baseline.
- the balance indicator's level 'moderate' (warning) or 'poor' (alert), with its
  explanation.
- no walk measured on the day, and many walks that could not be measured (a camera or
  tracking problem to check rather than a health finding).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping, Sequence
from datetime import date, timedelta, tzinfo
from typing import Any

from sqlalchemy.orm import Session

from gaitwatch.storage import repository
from gaitwatch.storage.models import MAIN_PARAMETERS
from gaitwatch.storage.schemas import Flag, NightlyReport
from gaitwatch.storage.summaries import (
    DayAggregate,
    daily_aggregates,
    day_bounds,
    local_day,
    median,
    rounded,
    store_daily_summaries,
    timezone_name,
    trends,
)

logger = logging.getLogger(__name__)

DEFAULT_BASELINE_WEEKS = 4
TREND_DAYS = 28
SLOW_SPEED_MPS = 0.8
SLOW_DAYS_OF_7 = 3
SPEED_DROP_MPS = 0.10
SPEED_TREND_MPS_PER_WEEK = -0.02
CV_RISE_PCT = 30.0
DOUBLE_SUPPORT_RISE_PTS = 5.0
ASYMMETRY_PCT = 10.0
ASYMMETRY_RISE_PTS = 5.0
MIN_BASELINE_EPISODES = 5
#: Levels of `assess_balance` that are flagged, with the flag's severity.
FLAGGED_LEVELS = {"moderate": "warning", "poor": "alert"}


def to_plain(value: Any) -> Any:
    """JSON-ready copy: numpy scalars to Python, floats rounded, tuples to lists."""
    if isinstance(value, Mapping):
        return {str(k): to_plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [to_plain(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # numpy scalar
        value = value.item()
    if isinstance(value, bool) or value is None or isinstance(value, int | str):
        return value
    if isinstance(value, float):
        return rounded(value, 6)
    if hasattr(value, "isoformat"):
        return value.isoformat()
    return str(value)


def _balance(
    recent: Sequence[Mapping[str, Any]], baseline: Sequence[Mapping[str, Any]]
) -> dict[str, Any] | None:
    try:
        from gaitwatch.tracker.gait.balance import assess_balance
    except ImportError:
        logger.warning("the balance indicator (gaitwatch.tracker.gait.balance) is not installed")
        return None
    plain: dict[str, Any] = to_plain(assess_balance(recent, baseline).to_dict())
    return plain


def _pct(value: float | None, base: float | None) -> float | None:
    if value is None or base is None or base == 0:
        return None
    return 100.0 * (value - base) / abs(base)


def _flags(
    *,
    today: DayAggregate,
    last7: Sequence[DayAggregate],
    baseline_medians: Mapping[str, float | None],
    baseline_episodes: int,
    trend: Mapping[str, Any],
    balance: Mapping[str, Any] | None,
) -> list[Flag]:
    flags: list[Flag] = []
    enough_baseline = baseline_episodes >= MIN_BASELINE_EPISODES
    med = today.medians

    slow = [
        a
        for a in last7
        if a.medians.get("speed_mps") is not None and a.medians["speed_mps"] < SLOW_SPEED_MPS
    ]
    if len(slow) >= SLOW_DAYS_OF_7:
        flags.append(
            Flag(
                code="slow_speed",
                severity="alert",
                message=f"walking speed below {SLOW_SPEED_MPS} m/s on {len(slow)} of the last "
                "7 days",
            )
        )
    speed, base_speed = med.get("speed_mps"), baseline_medians.get("speed_mps")
    if enough_baseline and speed is not None and base_speed is not None:
        if base_speed - speed >= SPEED_DROP_MPS:
            flags.append(
                Flag(
                    code="speed_below_baseline",
                    severity="warning",
                    message=f"walking speed {base_speed - speed:.2f} m/s below the personal "
                    f"baseline ({speed:.2f} vs {base_speed:.2f} m/s)",
                )
            )
    speed_trend = trend.get("speed_mps")
    if speed_trend is not None:
        slope, err = speed_trend["slope_per_week"], speed_trend["stderr_per_week"]
        if slope <= SPEED_TREND_MPS_PER_WEEK and slope + 2.0 * err < 0.0:
            flags.append(
                Flag(
                    code="speed_trend_down",
                    severity="warning",
                    message=f"walking speed falling by {-slope:.2f} m/s per week over the "
                    f"last {TREND_DAYS // 7} weeks",
                )
            )
    cv, base_cv = med.get("stride_time_cv_pct"), baseline_medians.get("stride_time_cv_pct")
    rise = _pct(cv, base_cv)
    if enough_baseline and rise is not None and rise >= CV_RISE_PCT:
        flags.append(
            Flag(
                code="stride_time_variability_up",
                severity="warning",
                message=f"stride-time variability up {rise:.0f} % on baseline "
                f"({cv:.1f} % vs {base_cv:.1f} %)",
            )
        )
    ds, base_ds = med.get("double_support_pct"), baseline_medians.get("double_support_pct")
    if enough_baseline and ds is not None and base_ds is not None:
        if ds - base_ds >= DOUBLE_SUPPORT_RISE_PTS:
            flags.append(
                Flag(
                    code="double_support_up",
                    severity="warning",
                    message=f"double support up {ds - base_ds:.0f} points on baseline "
                    f"({ds:.0f} % vs {base_ds:.0f} % of the gait cycle)",
                )
            )
    asym = med.get("step_asymmetry_pct")
    base_asym = baseline_medians.get("step_asymmetry_pct")
    if asym is not None and asym >= ASYMMETRY_PCT:
        if not enough_baseline or base_asym is None or asym - base_asym >= ASYMMETRY_RISE_PTS:
            flags.append(
                Flag(
                    code="step_asymmetry",
                    severity="warning",
                    message=f"steps of the two legs differ by {asym:.0f} % in length",
                )
            )
    if balance is not None and balance.get("enough_data"):
        level = str(balance.get("level") or "")
        if level in FLAGGED_LEVELS:
            flags.append(
                Flag(
                    code="balance",
                    severity=FLAGGED_LEVELS[level],
                    message=str(balance.get("explanation") or f"balance indicator {level}"),
                )
            )
    if not enough_baseline:
        flags.append(
            Flag(
                code="baseline_short",
                severity="info",
                message=f"not enough data for a personal baseline yet ({baseline_episodes} "
                f"measured walks in the previous weeks, {MIN_BASELINE_EPISODES} needed)",
            )
        )
    if today.measured == 0:
        flags.append(
            Flag(code="no_walks", severity="info", message="no walk was measured on this day")
        )
    unmeasured = sum(today.by_status.get(s, 0) for s in ("unmeasurable", "failed", "interrupted"))
    if unmeasured >= 3 and unmeasured * 2 >= today.episodes:
        flags.append(
            Flag(
                code="tracking_failures",
                severity="info",
                message=f"{unmeasured} of {today.episodes} walks could not be measured; check "
                "the camera's view and lighting",
            )
        )
    return flags


def compute_nightly_report(
    *,
    session: Session,
    day: date,
    tz: tzinfo,
    baseline_weeks: int = DEFAULT_BASELINE_WEEKS,
    store: bool = True,
) -> NightlyReport:
    """The report of local ``day``; with ``store`` it (and the day's summary) is saved.

    Does not commit; the caller's session does.
    """
    if baseline_weeks < 1:
        raise ValueError(f"baseline_weeks must be at least 1, got {baseline_weeks}")
    window = daily_aggregates(
        session=session, first=day - timedelta(days=TREND_DAYS - 1), last=day, tz=tz
    )
    today = window[-1]
    baseline_start, _ = day_bounds(day - timedelta(weeks=baseline_weeks), tz)
    day_start, day_end = day_bounds(day, tz)
    recent = repository.measured_gait(session=session, start=day_start, end=day_end)
    baseline = repository.measured_gait(session=session, start=baseline_start, end=day_start)
    baseline_medians = {k: median(g.get(k) for g in baseline) for k in MAIN_PARAMETERS}
    trend = trends([a for a in window if a.source != "none"] or window)
    balance = _balance(recent, baseline)
    changes = {
        key: {
            "value": rounded(today.medians.get(key)),
            "baseline": rounded(baseline_medians.get(key)),
            "change": rounded(
                None
                if today.medians.get(key) is None or baseline_medians.get(key) is None
                else today.medians[key] - baseline_medians[key]
            ),
            "change_pct": rounded(_pct(today.medians.get(key), baseline_medians.get(key)), 1),
        }
        for key in MAIN_PARAMETERS
    }
    report = NightlyReport(
        date=day,
        timezone=timezone_name(tz),
        episodes={
            "total": today.episodes,
            **today.by_status,
            "walking_s": rounded(today.walking_s, 1),
            "distance_m": rounded(today.distance_m, 2),
        },
        medians={k: rounded(today.medians.get(k)) for k in MAIN_PARAMETERS},
        baseline={
            "from": (day - timedelta(weeks=baseline_weeks)).isoformat(),
            "to": (day - timedelta(days=1)).isoformat(),
            "weeks": baseline_weeks,
            "episodes": len(baseline),
            "medians": {k: rounded(v) for k, v in baseline_medians.items()},
        },
        changes=changes,
        trends={"window_days": TREND_DAYS, **trend},
        balance=balance,
        flags=_flags(
            today=today,
            last7=window[-7:],
            baseline_medians=baseline_medians,
            baseline_episodes=len(baseline),
            trend=trend,
            balance=balance,
        ),
    )
    if store:
        store_daily_summaries(session=session, first=day, last=day, tz=tz)
        repository.save_nightly_report(
            session=session, day=day, timezone=timezone_name(tz), report_json=report_json(report)
        )
    return report


def report_json(report: NightlyReport) -> str:
    """The canonical stored text of a report (sorted keys, so it is reproducible)."""
    return json.dumps(report.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))


def load_report(*, session: Session, day: date) -> NightlyReport | None:
    """The stored report of ``day``, or None."""
    row = repository.get_nightly_report(session=session, day=day)
    return None if row is None else NightlyReport.model_validate_json(row.report_json)


def catch_up_reports(
    *,
    session: Session,
    until: date,
    tz: tzinfo,
    baseline_weeks: int = DEFAULT_BASELINE_WEEKS,
    max_days: int = 90,
) -> list[date]:
    """Compute and store the report of every day up to ``until`` (inclusive) that has none.

    Starts at the day of the first stored episode, at most ``max_days`` back; commits after
    each day so that a long catch-up interrupted halfway keeps what it did. Returns the
    days computed, oldest first (empty when every report exists).
    """
    first_start = repository.first_episode_start(session=session)
    if first_start is None:
        return []
    first = max(local_day(first_start, tz), until - timedelta(days=max_days - 1))
    if first > until:
        return []
    existing = repository.report_days(session=session, first=first, last=until)
    done: list[date] = []
    day = first
    while day <= until:
        if day not in existing:
            compute_nightly_report(
                session=session, day=day, tz=tz, baseline_weeks=baseline_weeks, store=True
            )
            session.commit()
            done.append(day)
        day += timedelta(days=1)
    if done:
        logger.info(
            "nightly reports computed for %d day(s): %s .. %s", len(done), done[0], done[-1]
        )
    return done
