"""Nightly reports: a month with a known trend is flagged; idempotent; catch-up; the CLI."""

from __future__ import annotations

import json
from datetime import date, datetime, time, timedelta
from pathlib import Path
from zoneinfo import ZoneInfo

import numpy as np
import pytest
from episode_factory import make_episode

from gaitwatch.daemon.cli import main as cli_main
from gaitwatch.storage import repository
from gaitwatch.storage.db import Database
from gaitwatch.storage.reports import catch_up_reports, compute_nightly_report, report_json
from gaitwatch.storage.summaries import day_bounds

FIRST = date(2026, 11, 1)


def _month(
    db: Database,
    tz: ZoneInfo,
    rng: np.random.Generator,
    speed: callable,  # type: ignore[valid-type]
    cv: callable = lambda d: 2.2,  # type: ignore[valid-type]
    days: range = range(30),
) -> None:
    with db.session(write=True) as session:
        for d in days:
            for hour in (9, 13, 18):
                start = datetime.combine(FIRST + timedelta(days=d), time(hour), tzinfo=tz)
                episode = make_episode(
                    rng,
                    start,
                    speed_mps=float(speed(d) + rng.normal(0.0, 0.03)),
                    stride_cv_pct=float(cv(d) + rng.normal(0.0, 0.1)),
                )
                repository.record_episode(session=session, episode=episode)


def _codes(report) -> set[str]:  # type: ignore[no-untyped-def]
    return {flag.code for flag in report.flags}


def test_a_month_of_falling_speed_is_flagged(db: Database, tz: ZoneInfo) -> None:
    rng = np.random.default_rng(10)
    _month(db, tz, rng, speed=lambda d: 1.15 - 0.4 * d / 29)  # -0.097 m/s per week
    day = FIRST + timedelta(days=29)
    with db.session(write=True) as session:
        report = compute_nightly_report(session=session, day=day, tz=tz)
    assert report.episodes["measured"] == 3 and report.episodes["total"] == 3
    assert report.medians["speed_mps"] == pytest.approx(0.75, abs=0.05)
    assert report.trends["speed_mps"]["slope_per_week"] == pytest.approx(-0.0966, abs=0.015)
    assert report.baseline["episodes"] == 28 * 3
    assert report.changes["speed_mps"]["change"] < -0.15
    assert {"speed_trend_down", "slow_speed", "speed_below_baseline"} <= _codes(report)
    messages = " | ".join(f.message for f in report.flags)
    assert "walking speed falling by 0.1" in messages
    assert "of the last 7 days" in messages
    assert report.balance is not None and report.balance["enough_data"] is True
    assert {"score", "level", "components", "thresholds", "baseline"} <= set(report.balance)
    assert "balance" in _codes(report)  # 0.75 m/s is below the indicator's poor bound


def test_a_steady_month_raises_no_speed_flag(db: Database, tz: ZoneInfo) -> None:
    rng = np.random.default_rng(11)
    _month(db, tz, rng, speed=lambda d: 1.1)
    with db.session(write=True) as session:
        report = compute_nightly_report(session=session, day=FIRST + timedelta(days=29), tz=tz)
    assert abs(report.trends["speed_mps"]["slope_per_week"]) < 0.02
    assert _codes(report) == set()
    assert report.balance is not None and report.balance["level"] == "good"


def test_stride_time_variability_rise_on_baseline(db: Database, tz: ZoneInfo) -> None:
    rng = np.random.default_rng(12)
    _month(db, tz, rng, speed=lambda d: 1.1, cv=lambda d: 3.3 if d == 29 else 2.0)
    with db.session(write=True) as session:
        report = compute_nightly_report(session=session, day=FIRST + timedelta(days=29), tz=tz)
    flag = next(f for f in report.flags if f.code == "stride_time_variability_up")
    assert flag.message.startswith("stride-time variability up 6")  # ~65 % on baseline
    assert "on baseline" in flag.message


def test_report_is_idempotent_and_ignores_later_days(db: Database, tz: ZoneInfo) -> None:
    rng = np.random.default_rng(13)
    _month(db, tz, rng, speed=lambda d: 1.0 + 0.002 * d, days=range(10))
    day = FIRST + timedelta(days=9)
    with db.session(write=True) as session:
        first = report_json(compute_nightly_report(session=session, day=day, tz=tz))
    with db.session(write=True) as session:
        second = report_json(compute_nightly_report(session=session, day=day, tz=tz))
    _month(db, tz, rng, speed=lambda d: 0.5, days=range(10, 12))  # later days change nothing
    with db.session(write=True) as session:
        third = report_json(compute_nightly_report(session=session, day=day, tz=tz))
        stored = repository.get_nightly_report(session=session, day=day)
        counts = repository.count_rows(session=session)
    assert first == second == third
    assert stored is not None and stored.report_json == first
    assert counts["nightly_reports"] == 1 and counts["daily_summaries"] == 1


def test_catch_up_computes_every_missed_night_once(db: Database, tz: ZoneInfo) -> None:
    rng = np.random.default_rng(14)
    _month(db, tz, rng, speed=lambda d: 1.0, days=range(0, 5))
    _month(db, tz, rng, speed=lambda d: 1.0, days=range(7, 10))  # box off on days 5 and 6
    days = [FIRST + timedelta(days=d) for d in range(10)]
    with db.session(write=True) as session:
        compute_nightly_report(session=session, day=days[3], tz=tz)
        kept = repository.get_nightly_report(session=session, day=days[3])
        assert kept is not None
        kept_json = kept.report_json
    with db.session(write=True) as session:
        done = catch_up_reports(session=session, until=days[9], tz=tz)
    assert done == days[:3] + days[4:]
    with db.session(write=True) as session:
        assert catch_up_reports(session=session, until=days[9], tz=tz) == []
        assert repository.get_nightly_report(session=session, day=days[3]).report_json == kept_json
        missed = compute_nightly_report(session=session, day=days[5], tz=tz, store=False)
        assert missed.episodes["total"] == 0 and "no_walks" in _codes(missed)
        assert repository.count_rows(session=session)["nightly_reports"] == 10
        # At most max_days back.
        assert catch_up_reports(
            session=session, until=days[9] + timedelta(3), tz=tz, max_days=2
        ) == [
            days[9] + timedelta(2),
            days[9] + timedelta(3),
        ]


def test_local_days_follow_daylight_saving(tz: ZoneInfo) -> None:
    start, end = day_bounds(date(2026, 3, 29), tz)  # clocks go forward in Europe
    assert end - start == timedelta(hours=23)
    start, end = day_bounds(date(2026, 10, 25), tz)
    assert end - start == timedelta(hours=25)


def test_report_command_prints_for_a_person_and_as_json(
    db: Database, db_path: Path, tz: ZoneInfo, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    rng = np.random.default_rng(15)
    _month(db, tz, rng, speed=lambda d: 1.15 - 0.4 * d / 29)
    day = FIRST + timedelta(days=29)
    args = ["--date", day.isoformat(), "--timezone", "Europe/Berlin"]

    assert cli_main(["report", "--database", str(db_path), *args]) == 0
    text = capsys.readouterr().out
    assert "nightly report for Monday 30 November 2026 (Europe/Berlin)" in text
    assert "Walks: 3 measured of 3" in text
    assert "walking speed falling by" in text and "Flags:" in text
    assert "computed now" in text  # the daemon had not stored it

    with db.session(write=True) as session:
        stored = report_json(compute_nightly_report(session=session, day=day, tz=tz))
    config = tmp_path / "config.toml"
    config.write_text(
        f'[[cameras]]\nname = "hallway"\ncalibration = "calib.toml"\n\n'
        f'[storage]\ndatabase = "{db_path.name}"\n\n[reports]\ntimezone = "Europe/Berlin"\n'
    )
    assert cli_main(["report", "--config", str(config), "--date", day.isoformat(), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == json.loads(stored)

    assert cli_main(["report", "--database", str(tmp_path / "none.db")]) == 2
    assert "no database at" in capsys.readouterr().err
    assert not (tmp_path / "none.db").exists()
    with pytest.raises(SystemExit):
        cli_main(["report", "--database", str(db_path), "--date", "2026-13-01"])
    assert "is not a date; write it YYYY-MM-DD" in capsys.readouterr().err


def test_local_timezone_follows_tz(monkeypatch: pytest.MonkeyPatch) -> None:
    from gaitwatch.storage.summaries import local_timezone, timezone_name

    monkeypatch.setenv("TZ", "America/Chicago")
    assert timezone_name(local_timezone()) == "America/Chicago"
    monkeypatch.setenv("TZ", ":Asia/Tokyo")
    assert timezone_name(local_timezone()) == "Asia/Tokyo"
