"""``gaitwatch report [--date YYYY-MM-DD] [--config FILE | --database PATH] [--json]
[--html OUT]``: print the nightly risk report of a day for a person to read (or as JSON);
``--html OUT`` also writes it as a printable page with its trend plots
(`gaitwatch.api.report_html`).

The stored report is printed when the daemon has computed it; otherwise it is computed
from the episodes on the spot (and not stored: the daemon is the only writer).
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
import tomllib
from datetime import date, datetime, timedelta, tzinfo
from pathlib import Path
from typing import Any
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

from gaitwatch.api.labels import LABELS
from gaitwatch.storage.schemas import NightlyReport

logger = logging.getLogger(__name__)

HELP = "print the nightly risk report of a day from the database"

MARKS = {"alert": "!!", "warning": " !", "info": " -"}


class ReportError(Exception):
    """A problem with the command's input, printed as one line."""


def _day(text: str) -> date:
    try:
        return date.fromisoformat(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a date; write it YYYY-MM-DD, e.g. 2026-12-01"
        ) from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--date",
        type=_day,
        metavar="YYYY-MM-DD",
        help="local day (default: yesterday)",
    )
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--config", metavar="FILE", help="the daemon's config ([storage] database)")
    source.add_argument("--database", metavar="PATH", help="the SQLite database file")
    parser.add_argument("--timezone", metavar="ZONE", help="IANA zone (default: config or system)")
    parser.add_argument("--json", action="store_true", help="print the report as JSON")
    parser.add_argument(
        "--html",
        metavar="OUT",
        help="also write the report with its trend plots as a printable HTML page to OUT",
    )


def _zone(name: str, where: str) -> ZoneInfo:
    try:
        return ZoneInfo(name)
    except (ZoneInfoNotFoundError, ValueError):
        raise ReportError(
            f"{where}: unknown time zone {name!r}; use a name like 'Europe/Paris'"
        ) from None


def _from_config(path_arg: str | None) -> tuple[Path, str | None]:
    """The database path and time zone name of the daemon config."""
    try:
        from gaitwatch.daemon import config as daemon_config
    except ImportError:
        daemon_config = None
    path = (
        daemon_config.config_path(path_arg)
        if daemon_config is not None
        else Path(path_arg or "/etc/gaitwatch/config.toml")
    )
    try:
        doc = tomllib.loads(path.read_text())
    except OSError as exc:
        raise ReportError(
            f"cannot read the config {path} ({exc.strerror or exc}); pass --config FILE or "
            "--database PATH"
        ) from None
    except tomllib.TOMLDecodeError as exc:
        raise ReportError(f"config {path} is not valid TOML: {exc}") from None
    base = path.resolve().parent
    if daemon_config is not None:
        try:
            cfg = daemon_config.parse_config(doc, base_dir=base)
        except daemon_config.ConfigError as exc:
            raise ReportError(f"config {path}: " + "; ".join(exc.messages)) from None
        return Path(cfg.storage.database), cfg.reports.timezone
    database = doc.get("storage", {}).get("database")
    if not isinstance(database, str):
        raise ReportError(f"config {path}: [storage] database is missing")
    db_path = Path(database).expanduser()
    return (db_path if db_path.is_absolute() else base / db_path), doc.get("reports", {}).get(
        "timezone"
    )


def _fmt(value: Any, digits: int) -> str:
    return "-" if value is None else f"{value:.{digits}f}"


def format_report(report: NightlyReport, *, computed_now: bool = False) -> str:
    """The report as text for a person: walks, medians against baseline, balance, flags."""
    lines = [
        f"gaitwatch nightly report for {report.date.strftime('%A %d %B %Y')} ({report.timezone})",
        "",
    ]
    ep = report.episodes
    others = [
        f"{ep[s]} {s.replace('_', ' ')}"
        for s in ("unmeasurable", "too_short", "skipped", "failed", "interrupted")
        if ep.get(s)
    ]
    walk = f"Walks: {ep.get('measured', 0)} measured of {ep.get('total', 0)}"
    walk += f" ({', '.join(others)})" if others else ""
    if ep.get("walking_s") is not None:
        walk += f"; {ep['walking_s']:.0f} s of walking over {ep.get('distance_m') or 0:.1f} m"
    lines += [walk, ""]
    base = report.baseline
    lines.append(
        f"{'':32}{'this day':>10}{'baseline':>12}{'change':>10}   "
        f"(baseline: {base.get('episodes', 0)} walks, {base.get('from')} to {base.get('to')})"
    )
    for key, (label, unit, digits, _) in LABELS.items():
        change = report.changes.get(key, {})
        pct = change.get("change_pct")
        lines.append(
            f"  {label + ' (' + unit + ')':30}{_fmt(change.get('value'), digits):>10}"
            f"{_fmt(change.get('baseline'), digits):>12}"
            f"{'-' if pct is None else f'{pct:+.0f} %':>10}"
        )
    lines.append("")
    if report.balance is not None:
        explanation = str(report.balance.get("explanation") or report.balance.get("level"))
        lines.append(
            explanation if explanation.startswith("Balance") else f"Balance: {explanation}"
        )
    else:
        lines.append("Balance: not available (the balance indicator is not installed)")
    trend_parts = []
    for key, trend in report.trends.items():
        if key in LABELS and isinstance(trend, dict):
            label, unit, digits, _ = LABELS[key]
            trend_parts.append(f"{label} {trend['slope_per_week']:+.{digits + 1}f} {unit} per week")
    if trend_parts:
        weeks = int(report.trends.get("window_days", 28)) // 7
        lines.append(f"Trends over {weeks} weeks: " + "; ".join(trend_parts))
    lines += ["", "Flags:" if report.flags else "Flags: none, nothing unusual."]
    lines += [f" {MARKS[f.severity]} {f.message}" for f in report.flags]
    if computed_now:
        lines += ["", "(computed now from the database; the daemon has not stored it yet)"]
    return "\n".join(lines)


def _html_target(text: str) -> Path:
    """Where ``--html`` writes; refused before any work when it cannot be written there."""
    path = Path(text).expanduser()
    if path.is_dir():
        raise ReportError(f"--html {path} is a folder; give a file name such as report.html")
    if not path.parent.is_dir():
        raise ReportError(f"--html {path}: the folder {path.parent} does not exist; create it")
    return path


def _write_atomically(path: Path, text: str) -> None:
    """Write beside ``path`` then rename over it, so a reader never sees half a page."""
    tmp = path.with_name(f".{path.name}.partial")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise ReportError(f"cannot write --html {path}: {exc.strerror or exc}") from None


def run(args: argparse.Namespace) -> int:
    from gaitwatch.storage.db import open_database
    from gaitwatch.storage.reports import compute_nightly_report, load_report, report_json
    from gaitwatch.storage.summaries import local_timezone

    try:
        zone_name: str | None = None
        if args.database:
            db_path = Path(args.database)
        else:
            db_path, zone_name = _from_config(args.config)
        tz: tzinfo
        if args.timezone:
            tz = _zone(args.timezone, "--timezone")
        elif zone_name:
            tz = _zone(zone_name, "[reports] timezone")
        else:
            tz = local_timezone()
        if not db_path.is_file():
            raise ReportError(
                f"no database at {db_path}; check [storage] database or pass --database PATH"
            )
        html_out = _html_target(args.html) if args.html else None
    except ReportError as exc:
        print(f"gaitwatch report: {exc}", file=sys.stderr)
        return 2
    day = args.date or (datetime.now(tz).date() - timedelta(days=1))
    database = open_database(db_path)
    try:
        with database.session() as session:
            report = load_report(session=session, day=day)
            computed_now = report is None
            if report is None:
                report = compute_nightly_report(session=session, day=day, tz=tz, store=False)
            if html_out is not None:
                from gaitwatch.api.report_html import nightly_report_html

                _write_atomically(html_out, nightly_report_html(session=session, day=day, tz=tz))
    except ReportError as exc:
        print(f"gaitwatch report: {exc}", file=sys.stderr)
        return 2
    finally:
        database.close()
    if args.json:
        print(json.dumps(json.loads(report_json(report)), indent=2, sort_keys=True))
    else:
        print(format_report(report, computed_now=computed_now))
    if html_out is not None:
        print(f"printable report written to {html_out}", file=sys.stderr)
    return 0
