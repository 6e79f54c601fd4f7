/* A trend plot as inline SVG, drawn at the container's width: the daily medians (a line
   and a dot per day), the baseline band (grey strip, dashed median) and each flagged night
   (dashed vertical line topped by a triangle). The printable report's api/svg_plot.py
   draws the same figure in Python. No library: a few createElementNS calls. */
"use strict";

const GaitPlot = (() => {
  const NS = "http://www.w3.org/2000/svg";
  const DAY_MS = 86400000;
  const M = { left: 56, right: 12, top: 16, bottom: 30 };

  function el(name, attrs, parent) {
    const node = document.createElementNS(NS, name);
    for (const [k, v] of Object.entries(attrs || {})) node.setAttribute(k, String(v));
    if (parent) parent.appendChild(node);
    return node;
  }

  function title(parent, text) {
    const t = el("title", {}, parent);
    t.textContent = text;
  }

  function day(iso) { // "YYYY-MM-DD" as a UTC midnight, so day differences are whole
    const [y, m, d] = iso.split("-").map(Number);
    return Date.UTC(y, m - 1, d);
  }

  function niceTicks(lo, hi, count) {
    const span = hi - lo;
    if (!(span > 0)) return { ticks: [lo], step: 1 };
    const raw = span / Math.max(1, count - 1);
    const mag = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= raw);
    const out = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + step * 1e-9; v += step) {
      out.push(Number(v.toFixed(10)));
    }
    return { ticks: out, step };
  }

  function range(series) {
    const values = series.points.map((p) => p.value);
    if (series.baseline) values.push(series.baseline.low, series.baseline.high);
    if (!values.length) return [0, 1];
    let lo = Math.min(...values), hi = Math.max(...values);
    const pad = (hi - lo) * 0.1 || Math.abs(hi) * 0.05 || 1;
    return [lo - pad, hi + pad];
  }

  /* Draw `series` (one entry of /api/v1/trends' series) into `container`, replacing what
     was there. `first`/`last` are ISO days, `flagged` the trends' flagged nights. */
  function draw(container, series, first, last, flagged) {
    const width = Math.max(280, Math.round(container.clientWidth || 640));
    const height = width < 500 ? 170 : 190;
    const f0 = day(first), nDays = Math.max(1, (day(last) - f0) / DAY_MS);
    const [lo, hi] = range(series);
    const pw = width - M.left - M.right, ph = height - M.top - M.bottom;
    const x = (iso) => M.left + (pw * (day(iso) - f0)) / DAY_MS / nDays;
    const y = (v) => M.top + (ph * (hi - v)) / (hi - lo);
    const unit = series.unit;
    const svg = el("svg", {
      class: "trend", role: "img", viewBox: `0 0 ${width} ${height}`,
      width, height, "aria-label": `${series.label} (${unit}), daily median, ` +
        `${series.points.length} days with a walk`,
    });
    title(svg, `${series.label} (${unit}), daily median`);
    const b = series.baseline;
    if (b) {
      const top = y(b.high), bottom = y(b.low);
      el("rect", { class: "baseline-band", x: M.left, y: top.toFixed(1), width: pw,
                   height: Math.max(1, bottom - top).toFixed(1) }, svg);
      const ym = y(b.median).toFixed(1);
      el("line", { class: "baseline-median", x1: M.left, x2: M.left + pw, y1: ym, y2: ym }, svg);
    }
    const { ticks, step } = niceTicks(lo, hi, 6);
    const tickDigits = Math.max(0, series.digits, -Math.floor(Math.log10(step || 1)));
    for (const t of ticks) {
      const yt = y(t);
      el("line", { class: "grid", x1: M.left, x2: M.left + pw, y1: yt, y2: yt }, svg);
      el("text", { x: M.left - 6, y: yt + 4, "text-anchor": "end" }, svg).textContent =
        t.toFixed(tickDigits);
    }
    // a tick on Mondays, every week or every few weeks, so that labels never collide
    const dayPx = pw / nDays;
    const every = 7 * Math.max(1, Math.ceil(52 / (7 * dayPx)));
    const firstDate = new Date(f0);
    let m = f0 + (((8 - firstDate.getUTCDay()) % 7) * DAY_MS);
    const label = (ms) => new Date(ms).toLocaleDateString(undefined,
      { day: "2-digit", month: "short", timeZone: "UTC" });
    for (; m <= day(last); m += every * DAY_MS) {
      const xt = M.left + (pw * (m - f0)) / DAY_MS / nDays;
      el("line", { class: "tick", x1: xt, x2: xt, y1: M.top + ph, y2: M.top + ph + 4,
                   stroke: "#000" }, svg);
      el("text", { x: xt, y: height - 8, "text-anchor": "middle" }, svg).textContent = label(m);
    }
    for (const night of flagged) {
      if (night.date < first || night.date > last) continue;
      const xf = x(night.date);
      const g = el("g", { class: "flag-mark", "data-date": night.date }, svg);
      title(g, `${night.date}: ${night.flags.map((f) => f.message).join("; ")}`);
      el("line", { x1: xf, x2: xf, y1: M.top, y2: M.top + ph }, g);
      const half = Math.max(2, Math.min(5, dayPx / 2 - 0.5));
      el("path", { d: `M${xf - half},${M.top - 8} L${xf + half},${M.top - 8} L${xf},${M.top} Z` },
         g);
    }
    if (series.points.length > 1) {
      el("polyline", { class: "trend-line", points: series.points
        .map((p) => `${x(p.date).toFixed(1)},${y(p.value).toFixed(1)}`).join(" ") }, svg);
    }
    for (const p of series.points) {
      const c = el("circle", { class: "point", cx: x(p.date).toFixed(1),
                               cy: y(p.value).toFixed(1), r: 3, "data-date": p.date }, svg);
      title(c, `${p.date}: ${p.value.toFixed(series.digits)} ${unit} (${p.walks} walks)`);
    }
    el("rect", { class: "frame", x: M.left, y: M.top, width: pw, height: ph }, svg);
    container.replaceChildren(svg);
    return svg;
  }

  return { draw };
})();
