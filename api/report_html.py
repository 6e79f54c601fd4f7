"""The printable nightly report: one self-contained HTML page (inline CSS and SVG, no
script, nothing fetched) with the report's numbers and the trend plots of the weeks before.

Public::

    nightly_report_html(*, session, day, tz, baseline_weeks=4) -> str
    render_report_html(report, trends, *, computed_now=False, version="") -> str

`nightly_report_html` takes the stored report of ``day`` or, when the daemon has not stored
one, computes it without storing (a read session is enough). ``gaitwatch report --html OUT``
and ``GET /api/v1/reports/nightly/html`` both serve it; a browser prints it to paper or PDF.
"""

from __future__ import annotations

from datetime import date, timedelta, tzinfo
from html import escape
from importlib.metadata import PackageNotFoundError, version
from typing import Any

from sqlalchemy.orm import Session

from gaitwatch.api.labels import LABELS
from gaitwatch.api.svg_plot import trend_svg
from gaitwatch.api.trends import trend_data
from gaitwatch.storage.reports import DEFAULT_BASELINE_WEEKS, TREND_DAYS
from gaitwatch.storage.schemas import NightlyReport
from gaitwatch.storage.summaries import day_bounds

SEVERITY_WORDS = {"alert": "Alert", "warning": "Warning", "info": "Note"}

CSS = """
body { font: 15px/1.45 system-ui, sans-serif; color: #000; margin: 1.5rem auto;
       max-width: 46rem; padding: 0 1rem; }
h1 { font-size: 1.4rem; margin-bottom: 0.2rem; } h2 { font-size: 1.1rem; margin-top: 1.6rem; }
.sub { color: #333; margin-top: 0; }
table { border-collapse: collapse; width: 100%; }
th, td { text-align: right; padding: 0.2rem 0.5rem; border-bottom: 1px solid #bbb; }
th:first-child, td:first-child { text-align: left; }
.flags li { margin: 0.2rem 0; } .sev { font-weight: 700; }
figure { margin: 1rem 0; break-inside: avoid; page-break-inside: avoid; }
figcaption { font-weight: 600; } figcaption span { font-weight: 400; }
svg.trend { width: 100%; height: auto; max-width: 640px; }
.legend { font-size: 0.85rem; color: #333; }
footer { margin-top: 2rem; font-size: 0.8rem; color: #444; }
@media print { body { margin: 0; max-width: none; font-size: 11pt; }
               a { color: #000; text-decoration: none; } }
"""


def _version() -> str:
    try:
        return version("gaitwatch")
    except PackageNotFoundError:
        return "0+unknown"


def _fmt(value: Any, digits: int) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


#: The statuses of walks that were not measured, in the report's words.
OTHER_STATUS_WORDS = {
    "unmeasurable": "not measurable",
    "too_short": "too short",
    "skipped": "skipped",
    "failed": "failed",
    "interrupted": "interrupted",
    "processing": "being measured",
}


def _walks(report: NightlyReport) -> str:
    ep = report.episodes
    others = [f"{ep[s]} {words}" for s, words in OTHER_STATUS_WORDS.items() if ep.get(s)]
    text = f"{ep.get('measured', 0)} walks measured of {ep.get('total', 0)}"
    text += f" ({', '.join(others)})" if others else ""
    if ep.get("walking_s") is not None:
        text += f"; {ep['walking_s']:.0f} s of walking over {ep.get('distance_m') or 0:.1f} m"
    return text


def _flags(report: NightlyReport) -> str:
    if not report.flags:
        return "<p>No flags: nothing unusual on this day.</p>"
    items = "".join(
        f'<li><span class="sev">{SEVERITY_WORDS[f.severity]}:</span> {escape(f.message)}</li>'
        for f in report.flags
    )
    return f'<ul class="flags">{items}</ul>'


def _numbers(report: NightlyReport) -> str:
    base = report.baseline
    rows = []
    for key, label in LABELS.items():
        change = report.changes.get(key, {})
        pct = change.get("change_pct")
        rows.append(
            f"<tr><td>{escape(label.label)} ({escape(label.unit)})</td>"
            f"<td>{_fmt(change.get('value'), label.digits)}</td>"
            f"<td>{_fmt(change.get('baseline'), label.digits)}</td>"
            f"<td>{'–' if pct is None else f'{pct:+.0f} %'}</td></tr>"
        )
    caption = (
        f"Baseline: {base.get('episodes', 0)} measured walks from {base.get('from')} "
        f"to {base.get('to')}"
    )
    return (
        f"<table><caption class='legend'>{escape(caption)}</caption>"
        "<thead><tr><th>parameter</th><th>this day</th><th>baseline</th><th>change</th>"
        f"</tr></thead><tbody>{''.join(rows)}</tbody></table>"
    )


def _balance(report: NightlyReport) -> str:
    balance = report.balance
    if balance is None:
        return "<p>Not available: the balance indicator is not installed.</p>"
    score = balance.get("score")
    head = f"<p><strong>{escape(str(balance.get('level')))}</strong>"
    head += f" (score {score:.0f} of 100)" if isinstance(score, int | float) else ""
    head += f". {escape(str(balance.get('explanation') or ''))}</p>"
    rows = []
    for c in balance.get("components", []):
        label = LABELS.get(str(c.get("key")))
        digits = label.digits if label else 2
        threshold = c.get("threshold") or {}
        rows.append(
            f"<tr><td>{escape(str(c.get('name')))}</td>"
            f"<td>{_fmt(c.get('value'), digits)}</td><td>{_fmt(c.get('baseline'), digits)}</td>"
            f"<td>{escape(str(threshold.get('good')))} / {escape(str(threshold.get('poor')))}</td>"
            f"<td>{escape(str(c.get('status')))}</td><td>{escape(str(c.get('trend')))}</td></tr>"
        )
    table = (
        "<table><thead><tr><th>component</th><th>value</th><th>baseline</th>"
        "<th>good / poor</th><th>status</th><th>against baseline</th></tr></thead>"
        f"<tbody>{''.join(rows)}</tbody></table>"
    )
    sources = "".join(
        f"<li>{escape(str(c.get('name')))}: {escape(str(c.get('source')))}</li>"
        for c in balance.get("components", [])
    )
    return f"{head}{table}<p class='legend'>Evidence:</p><ul class='legend'>{sources}</ul>"


def _plots(trends: dict[str, Any]) -> str:
    first, last = date.fromisoformat(trends["from"]), date.fromisoformat(trends["to"])
    figures = []
    for series in trends["series"]:
        outside = series.get("outside")
        note = f" <span>— {escape(outside['text'])}</span>" if outside else ""
        band = series.get("baseline")
        if not series["points"]:
            body = "<p>No walk measured in these weeks.</p>"
        else:
            body = trend_svg(series, first=first, last=last, flagged=trends["flagged"])
        if band is None:
            body += "<p class='legend'>No baseline band yet: too few walks in the baseline.</p>"
        figures.append(
            f"<figure><figcaption>{escape(series['label'])} ({escape(series['unit'])})"
            f"{note}</figcaption>{body}</figure>"
        )
    legend = (
        "<p class='legend'>Dots: the daily median of the day's walks. Grey band: the middle "
        "half of the walks of the baseline weeks, dashed line their median. Dashed vertical "
        "line with a triangle: a night whose report raised a warning or an alert.</p>"
    )
    return legend + "".join(figures)


def render_report_html(
    report: NightlyReport,
    trends: dict[str, Any],
    *,
    computed_now: bool = False,
    version: str = "",
) -> str:
    """The page of ``report`` with the plots of ``trends`` (`gaitwatch.api.trends` data)."""
    day = report.date.strftime("%A %d %B %Y")
    weeks = int(report.trends.get("window_days", TREND_DAYS)) // 7
    note = (
        "<p><em>Computed now from the database; the daemon has not stored this report yet.</em></p>"
        if computed_now
        else ""
    )
    return (
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
        "<meta name='viewport' content='width=device-width, initial-scale=1'>"
        f"<title>gaitwatch report {report.date.isoformat()}</title><style>{CSS}</style>"
        "</head><body>"
        f"<h1>Nightly gait report, {escape(day)}</h1>"
        f"<p class='sub'>{escape(report.timezone)} · {escape(_walks(report))}</p>{note}"
        f"<h2>Flags</h2>{_flags(report)}"
        f"<h2>Balance</h2>{_balance(report)}"
        f"<h2>This day against the baseline</h2>{_numbers(report)}"
        f"<h2>The last {weeks} weeks</h2>{_plots(trends)}"
        f"<footer>gaitwatch {escape(version or _version())}: numbers measured from "
        "silhouettes at home; no image is kept. Not a diagnosis: discuss changes with a "
        "clinician.</footer></body></html>"
    )


def nightly_report_html(
    *, session: Session, day: date, tz: tzinfo, baseline_weeks: int = DEFAULT_BASELINE_WEEKS
) -> str:
    """The printable report of local ``day``: stored, or computed now (not stored)."""
    from gaitwatch.storage.reports import compute_nightly_report, load_report

    report = load_report(session=session, day=day)
    computed_now = report is None
    if report is None:
        report = compute_nightly_report(
            session=session, day=day, tz=tz, baseline_weeks=baseline_weeks, store=False
        )
    weeks = int(report.baseline.get("weeks") or baseline_weeks)
    baseline_start, _ = day_bounds(day - timedelta(weeks=weeks), tz)
    day_start, _ = day_bounds(day, tz)
    window = int(report.trends.get("window_days", TREND_DAYS))
    trends = trend_data(
        session=session,
        tz=tz,
        first=day - timedelta(days=window - 1),
        last=day,
        baseline_start=baseline_start,
        baseline_end=day_start,
    )
    return render_report_html(report, trends, computed_now=computed_now)
