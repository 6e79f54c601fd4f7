"""A trend plot as inline SVG text, for the printable report (no JavaScript, no library).

``trend_svg(series, first=, last=, flagged=)`` draws one parameter of `gaitwatch.api.trends`
data: the daily medians as a line with a dot per day, the baseline band (the middle half of
the baseline walks) as a grey strip with its median dashed, and each flagged night as a
dashed vertical line topped by a triangle. Shapes and greys carry the meaning, so the plot
reads the same printed in black and white. The dashboard's `plot.js` draws the same figure.
"""

from __future__ import annotations

import math
from datetime import date, timedelta
from html import escape
from typing import Any

WIDTH, HEIGHT = 640, 190
LEFT, RIGHT, TOP, BOTTOM = 56, 12, 16, 30


def _nice_ticks(lo: float, hi: float, count: int = 4) -> list[float]:
    """About ``count`` round values spanning ``lo..hi`` (steps of 1, 2 or 5 x 10^k)."""
    span = hi - lo
    if span <= 0:
        return [lo]
    raw = span / max(1, count - 1)
    mag = 10.0 ** int(f"{raw:e}".split("e")[1])
    step = next(m * mag for m in (1.0, 2.0, 5.0, 10.0) if m * mag >= raw)
    start = step * round(lo / step + 0.4999)
    ticks = []
    v = start
    while v <= hi + 1e-9 * step:
        ticks.append(round(v, 10))
        v += step
    return ticks


def value_range(series: dict[str, Any]) -> tuple[float, float]:
    """The y range: every point and the band, with a margin of a tenth of the span."""
    values = [p["value"] for p in series["points"]]
    band = series.get("baseline")
    if band is not None:
        values += [band["low"], band["high"]]
    if not values:
        return 0.0, 1.0
    lo, hi = min(values), max(values)
    pad = (hi - lo) * 0.1 or abs(hi) * 0.05 or 1.0
    return lo - pad, hi + pad


def _fmt(value: float, digits: int) -> str:
    return f"{value:.{max(0, digits)}f}"


def trend_svg(
    series: dict[str, Any],
    *,
    first: date,
    last: date,
    flagged: list[dict[str, Any]],
    width: int = WIDTH,
    height: int = HEIGHT,
) -> str:
    """One parameter's trend plot as an ``<svg>`` element; see the module docstring."""
    n_days = max(1, (last - first).days)
    lo, hi = value_range(series)
    plot_w, plot_h = width - LEFT - RIGHT, height - TOP - BOTTOM

    def x(day: date) -> float:
        return LEFT + plot_w * (day - first).days / n_days

    def y(value: float) -> float:
        return TOP + plot_h * (hi - value) / (hi - lo)

    digits = int(series["digits"])
    title = f"{series['label']} ({series['unit']}), daily median"
    parts = [
        f'<svg class="trend" role="img" viewBox="0 0 {width} {height}" '
        f'width="{width}" height="{height}" xmlns="http://www.w3.org/2000/svg">',
        f"<title>{escape(title)}</title>",
    ]
    band = series.get("baseline")
    if band is not None:
        top, bottom = y(band["high"]), y(band["low"])
        parts.append(
            f'<rect class="baseline-band" x="{LEFT}" y="{top:.1f}" width="{plot_w}" '
            f'height="{max(1.0, bottom - top):.1f}" fill="#d9d9d9"/>'
        )
        ym = y(band["median"])
        parts.append(
            f'<line class="baseline-median" x1="{LEFT}" x2="{LEFT + plot_w}" y1="{ym:.1f}" '
            f'y2="{ym:.1f}" stroke="#777" stroke-dasharray="5 3"/>'
        )
    ticks = _nice_ticks(lo, hi, 6)
    step = ticks[1] - ticks[0] if len(ticks) > 1 else 1.0
    tick_digits = max(0, digits, -math.floor(math.log10(step)))
    for tick in ticks:
        yt = y(tick)
        parts.append(
            f'<line x1="{LEFT}" x2="{LEFT + plot_w}" y1="{yt:.1f}" y2="{yt:.1f}" '
            'stroke="#eee"/>'
            f'<text x="{LEFT - 6}" y="{yt + 4:.1f}" text-anchor="end" font-size="11">'
            f"{_fmt(tick, tick_digits)}</text>"
        )
    day = first + timedelta(days=(7 - first.weekday()) % 7)  # Mondays
    while day <= last:
        xt = x(day)
        parts.append(
            f'<line x1="{xt:.1f}" x2="{xt:.1f}" y1="{TOP + plot_h}" y2="{TOP + plot_h + 4}" '
            'stroke="#000"/>'
            f'<text x="{xt:.1f}" y="{height - 8}" text-anchor="middle" font-size="11">'
            f"{day.strftime('%d %b')}</text>"
        )
        day += timedelta(days=7)
    for night in flagged:
        d = date.fromisoformat(night["date"])
        if not first <= d <= last:
            continue
        xf = x(d)
        text = "; ".join(f["message"] for f in night["flags"])
        parts.append(
            f'<g class="flag-mark"><title>{escape(night["date"])}: {escape(text)}</title>'
            f'<line x1="{xf:.1f}" x2="{xf:.1f}" y1="{TOP}" y2="{TOP + plot_h}" stroke="#000" '
            'stroke-dasharray="2 2"/>'
            f'<path d="M{xf - 5:.1f},{TOP - 8} L{xf + 5:.1f},{TOP - 8} L{xf:.1f},{TOP} Z"/>'
            "</g>"
        )
    points = [(date.fromisoformat(p["date"]), float(p["value"])) for p in series["points"]]
    if len(points) > 1:
        path = " ".join(f"{x(d):.1f},{y(v):.1f}" for d, v in points)
        parts.append(
            f'<polyline class="trend-line" points="{path}" fill="none" stroke="#000" '
            'stroke-width="1.5"/>'
        )
    for d, v in points:
        parts.append(
            f'<circle class="point" cx="{x(d):.1f}" cy="{y(v):.1f}" r="2.5" fill="#000">'
            f"<title>{d.isoformat()}: {_fmt(v, digits)} {escape(series['unit'])}</title>"
            "</circle>"
        )
    parts.append(
        f'<rect x="{LEFT}" y="{TOP}" width="{plot_w}" height="{plot_h}" fill="none" stroke="#000"/>'
    )
    parts.append("</svg>")
    return "".join(parts)
