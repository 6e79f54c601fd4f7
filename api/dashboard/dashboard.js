/* The caregiver's dashboard. The page ships no data: it asks for the API token once,
   keeps it in sessionStorage (this tab only) and reads the token-guarded REST API. */
"use strict";

(() => {
  const KEY = "gaitwatch-token";
  const $ = (id) => document.getElementById(id);
  const STATUS_WORDS = {
    measured: "measured", unmeasurable: "not measurable", too_short: "too short to measure",
    skipped: "skipped", failed: "could not be measured", interrupted: "interrupted",
    processing: "being measured",
  };
  const LEVEL_WORDS = {
    good: "Balance looks good",
    moderate: "Balance: some signs to watch",
    poor: "Balance: clear signs of fall risk",
    "not enough data": "Not enough walks yet to judge balance",
  };
  const CAMERA_WORDS = {
    running: "running", reconnecting: "not delivering frames (reconnecting)",
    ended: "ended (its video file finished)", error: "down (error)", starting: "starting",
  };
  let last = null; // the latest trends, redrawn on resize

  class Unauthorized extends Error {}

  function token() { return sessionStorage.getItem(KEY); }

  function text(tag, content, cls) {
    const node = document.createElement(tag);
    node.textContent = content;
    if (cls) node.className = cls;
    return node;
  }

  /* An ISO time with offset, shown as the person's own local time (the API gives it in
     their zone), whatever zone this browser is in. */
  function localTime(iso) {
    const [d, t] = iso.split("T");
    const [y, mo, da] = d.split("-").map(Number);
    const date = new Date(Date.UTC(y, mo - 1, da)).toLocaleDateString(undefined,
      { weekday: "short", day: "numeric", month: "short", timeZone: "UTC" });
    return `${date} ${t.slice(0, 5)}`; // 24-hour clock: short, and never ambiguous
  }

  function fmt(value, digits) {
    return value === null || value === undefined ? "–" : Number(value).toFixed(digits);
  }

  async function api(path, { optional = false } = {}) {
    const res = await fetch(path, { headers: { Authorization: `Bearer ${token()}` },
                                    cache: "no-store" });
    if (res.status === 401) throw new Unauthorized();
    if (optional && res.status === 404) return null;
    if (!res.ok) {
      let detail = res.statusText;
      try { detail = (await res.json()).detail || detail; } catch (e) { /* not JSON */ }
      throw new Error(`${path}: ${res.status} ${detail}`);
    }
    return res.json();
  }

  function showLogin(message) {
    sessionStorage.removeItem(KEY);
    $("main").hidden = true;
    $("toolbar").hidden = true;
    $("login").hidden = false;
    $("login-error").textContent = message || "";
    $("as-of").textContent = "";
    $("token").value = "";
    $("token").focus();
  }

  function renderHealth(h) {
    const problems = h.problems || [];
    $("health-summary").replaceChildren(
      text("span", h.status === "ok" ? "Everything is running." : "Something needs a look.",
           `state ${h.status === "ok" ? "running" : "error"}`),
      document.createTextNode(` gaitwatch ${h.version}`));
    const cams = $("cameras");
    cams.replaceChildren();
    if (!h.cameras.length) cams.append(text("li", "No camera is configured."));
    for (const c of h.cameras) {
      const li = document.createElement("li");
      li.append(text("span", `Camera ${c.name}: `),
                text("span", CAMERA_WORDS[c.state] || c.state, `state ${c.state}`));
      if (c.state === "running" && c.fps) li.append(` at ${fmt(c.fps, 1)} frames/s`);
      if (c.state === "reconnecting" || c.state === "error") {
        li.append(text("span", " — check that the camera is plugged in and powered, and its " +
                       "[[cameras]] source in the config.", "note"));
      }
      cams.append(li);
    }
    const pool = h.worker_pool;
    $("workers").textContent =
      `Workers: ${h.workers} running${pool ? ` of ${pool.count}` : ""}; ` +
      `${h.queue_depth} walk${h.queue_depth === 1 ? "" : "s"} waiting to be measured.`;
    $("problems").replaceChildren(...problems.map((p) => text("li", p)));
  }

  function renderBalance(b, trends) {
    const level = $("balance-level");
    const outside = trends.series.filter((s) => s.outside);
    // a score still in the good band while walks have worsened is not "looks good" in green:
    // the caregiver is to look at the evidence below it
    const worsened = outside.length > 0 || b.components.some((c) => c.trend === "worse");
    const watch = b.level === "good" && worsened;
    level.textContent = watch ? "Balance score still good, but walking has worsened"
      : LEVEL_WORDS[b.level] || b.level;
    level.className = `level ${watch ? "moderate" : b.level.replace(/ /g, "-")}`;
    if (b.score !== null && b.score !== undefined) level.textContent += ` (${fmt(b.score, 0)}/100)`;
    $("balance-explanation").textContent = b.explanation;
    const evidence = outside.map((s) => text("li", s.outside.text));
    if (!evidence.length) {
      evidence.push(text("li", "No parameter has been outside its usual range on the latest " +
                         "days."));
    }
    $("evidence").replaceChildren(...evidence);
    const body = $("components").tBodies[0];
    body.replaceChildren();
    for (const c of b.components) {
      const tr = document.createElement("tr");
      const d = c.key === "speed_mps" || c.key === "step_width_m" ? 2 : 1;
      tr.append(text("td", c.name), text("td", fmt(c.value, d), "num"),
                text("td", fmt(c.baseline, d), "num"),
                text("td", `${c.threshold.good} / ${c.threshold.poor}`, "num thr"),
                text("td", c.trend === "worse" ? `${c.status}, worse than usual` : c.status));
      tr.title = c.source;
      body.append(tr);
    }
    const w = trends.baseline_window;
    const note = $("baseline-note");
    if (w.needed > 0) {
      const when = w.days_left === null || w.days_left === undefined ? ""
        : `, about ${w.days_left} more day${w.days_left === 1 ? "" : "s"}`;
      note.textContent = `Not enough data for the usual range yet: it needs ` +
        `${w.needed} more measured walk${w.needed === 1 ? "" : "s"} older than the last ` +
        `week${when}.`;
    } else {
      note.textContent = `Usual values: the ${w.episodes} measured walks from ` +
        `${w.from.slice(0, 10)} to ${w.to.slice(0, 10)}.`;
    }
  }

  function valuesTable(series) {
    const details = document.createElement("details");
    details.append(text("summary", `The numbers (${series.points.length} days)`));
    const table = document.createElement("table");
    const head = table.createTHead().insertRow();
    head.append(text("th", "day"), text("th", `median (${series.unit})`, "num"),
                text("th", "walks", "num"));
    const body = table.createTBody();
    for (const p of series.points.slice().reverse()) {
      const tr = body.insertRow();
      tr.append(text("td", p.date), text("td", fmt(p.value, series.digits), "num"),
                text("td", String(p.walks), "num"));
    }
    details.append(table);
    return details;
  }

  function renderPlots(trends) {
    const plots = $("plots");
    plots.replaceChildren();
    for (const s of trends.series) {
      const fig = document.createElement("figure");
      fig.className = "plot";
      fig.dataset.key = s.key;
      const cap = document.createElement("figcaption");
      cap.append(`${s.label} (${s.unit})`);
      const lastPoint = s.points[s.points.length - 1];
      if (lastPoint) {
        cap.append(text("span", ` latest ${fmt(lastPoint.value, s.digits)} on ${lastPoint.date}` +
          (s.baseline ? `, usual ${fmt(s.baseline.low, s.digits)}–` +
                        `${fmt(s.baseline.high, s.digits)}` : ""), "sub"));
      }
      if (s.outside) cap.append(text("span", ` — ${s.outside.text}`, "outside"));
      fig.append(cap);
      const box = document.createElement("div");
      box.className = "plot-box";
      fig.append(box);
      plots.append(fig);
      if (!s.points.length) {
        box.append(text("p", "No walk measured in this period.", "note"));
        continue;
      }
      GaitPlot.draw(box, s, trends.from, trends.to, trends.flagged);
      fig.append(valuesTable(s));
    }
  }

  function renderFlagged(trends) {
    const list = $("flagged-list");
    const items = trends.flagged.slice().reverse().map((n) => {
      const li = document.createElement("li");
      li.append(text("span", `${n.date}: `, `sev ${n.severity}`),
                n.flags.map((f) => f.message).join("; "));
      return li;
    });
    if (!items.length) items.push(text("li", "No night in this period raised a warning."));
    list.replaceChildren(...items);
  }

  function renderReport(report) {
    const body = $("report-body");
    body.replaceChildren();
    if (!report) {
      body.append(text("p", "No nightly report yet: the box writes one each night for the " +
                       "day before.", "note"));
      return;
    }
    const ep = report.episodes;
    body.append(text("p", `${report.date}: ${ep.measured || 0} walks measured of ` +
                     `${ep.total || 0}.`));
    const ul = document.createElement("ul");
    for (const f of report.flags) {
      const li = document.createElement("li");
      li.append(text("span", `${f.severity}: `, `sev ${f.severity}`), f.message);
      ul.append(li);
    }
    if (!report.flags.length) ul.append(text("li", "No flags: nothing unusual."));
    body.append(ul);
  }

  function renderEpisodes(page) {
    const body = $("episode-table").tBodies[0];
    body.replaceChildren();
    for (const e of page.items) {
      const tr = document.createElement("tr");
      tr.dataset.status = e.status;
      const when = localTime(e.start);
      const status = text("td", STATUS_WORDS[e.status] || e.status);
      if (e.reason) status.append(text("div", e.reason, "note"));
      tr.append(text("td", when, "when"), text("td", e.camera, "cam"), status,
                text("td", fmt(e.gait.speed_mps, 2), "num"),
                text("td", fmt(e.quality, 2), "num qual"));
      body.append(tr);
    }
    if (!page.items.length) {
      const tr = body.insertRow();
      const td = text("td", "No walk recorded yet.");
      td.colSpan = 5;
      tr.append(td);
    }
  }

  async function load() {
    $("load-error").hidden = true;
    const days = $("period").value;
    try {
      const [health, trends, balance, report, page] = await Promise.all([
        fetch("/health", { cache: "no-store" }).then((r) => r.json()),
        api(`/api/v1/trends?days=${days}`),
        api("/api/v1/balance"),
        api("/api/v1/reports/nightly", { optional: true }),
        api("/api/v1/episodes?limit=20"),
      ]);
      $("login").hidden = true;
      $("main").hidden = false;
      $("toolbar").hidden = false;
      $("as-of").textContent = `As of ${localTime(trends.as_of)} (${trends.timezone})`;
      renderHealth(health);
      const none = page.items.length === 0;
      $("empty").hidden = !none;
      for (const id of ["balance", "trends", "report", "flagged-nights", "episodes"]) {
        $(id).hidden = none;
      }
      last = trends;
      renderBalance(balance, trends);
      renderPlots(trends);
      renderFlagged(trends);
      renderReport(report);
      renderEpisodes(page);
      document.body.dataset.loaded = "true";
      document.body.dataset.days = days; // which period is drawn (for tests and print)
    } catch (err) {
      if (err instanceof Unauthorized) {
        showLogin(token() ? "That token was refused: copy it again from the token file." : "");
        return;
      }
      $("load-error").hidden = false;
      $("load-error").textContent = `Could not load the dashboard: ${err.message}`;
    }
  }

  async function openReport() {
    const url = last && last.to ? "/api/v1/reports/nightly/html" : null;
    if (!url) return;
    const res = await fetch(url, { headers: { Authorization: `Bearer ${token()}` } });
    if (!res.ok) {
      $("load-error").hidden = false;
      $("load-error").textContent = res.status === 404
        ? "No nightly report yet: the box writes one each night for the day before."
        : `Could not open the report: ${res.status}`;
      return;
    }
    const blob = new Blob([await res.text()], { type: "text/html" });
    const link = URL.createObjectURL(blob);
    window.open(link, "_blank", "noopener");
    setTimeout(() => URL.revokeObjectURL(link), 60000);
  }

  document.addEventListener("DOMContentLoaded", () => {
    $("login-form").addEventListener("submit", (ev) => {
      ev.preventDefault();
      sessionStorage.setItem(KEY, $("token").value.trim());
      $("login-error").textContent = "";
      load();
    });
    $("sign-out").addEventListener("click", () => showLogin("Token forgotten."));
    $("refresh").addEventListener("click", load);
    $("period").addEventListener("change", load);
    $("print-page").addEventListener("click", () => window.print());
    $("open-report").addEventListener("click", openReport);
    let pending = 0;
    window.addEventListener("resize", () => {
      clearTimeout(pending);
      pending = setTimeout(() => { if (last && !$("main").hidden) renderPlots(last); }, 150);
    });
    if (token()) load(); else showLogin("");
  });
})();
