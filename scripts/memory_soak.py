#!/usr/bin/env python3
"""Soak test of the daemon's memory: run `gaitwatch run` on a looping walk video, sample RSS.

Not part of the package; a measurement for issue 7 ("the daemon's memory must
not grow over an hour"). It renders the demo scene (a person walks into an
empty room, across a side view and out; `gaitwatch.daemon.scene_files.demo_scene`)
into a temporary folder, writes a config whose camera plays that file with
``loop = true`` (at the file's frame rate, so an hour of video is an hour of
wall time), with the database and token file in the same folder and the API
on a free loopback port, and starts the real daemon as a child process.

Every ``--interval`` seconds it reads VmRSS and VmHWM from /proc/PID/status (and
Pss from /proc/PID/smaps_rollup, which counts a shared library's pages once among
the processes that map it, so the processes' Pss add up) of
the daemon and of each of its descendants (the tracker worker processes, the
multiprocessing resource tracker) and the number of episodes in the SQLite
database. At the end it prints a table and one JSON line: per process the RSS
at start (first sample), after 5 and 10 minutes, peak and end, the end's change
against the 5-minute value (the issue's criterion), and the slope of RSS
in MB per hour fitted over the second half of the run (start-up growth such
as lazily compiled numba kernels and allocator warm-up excluded), and the
median RSS of each 10 minutes (single samples catch per-episode peaks).

Usage::

    nice -n 19 .venv/bin/python scripts/memory_soak.py --minutes 60 > soak.txt 2>&1 &

Linux only (reads /proc); stdlib only, plus gaitwatch itself to render the scene.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import sqlite3
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any


def proc_status(pid: int) -> dict[str, int] | None:
    """VmRSS and VmHWM (kB) of a process, and its Pss where the kernel tells it; None when gone.

    RSS counts every shared page (numpy, numba's LLVM, OpenCV) in each process
    that maps it; Pss shares such a page among them, so the processes' Pss add
    up to the memory they take together.
    """
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    out = {}
    for line in text.splitlines():
        key, _, value = line.partition(":")
        if key in ("VmRSS", "VmHWM"):
            out[key] = int(value.split()[0])
    try:
        for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
            key, _, value = line.partition(":")
            if key == "Pss":
                out["Pss"] = int(value.split()[0])
    except (OSError, ValueError, IndexError):
        pass
    return out if "VmRSS" in out else None


def children_map() -> dict[int, list[int]]:
    """Parent pid -> child pids of every process /proc lists."""
    kids: dict[int, list[int]] = {}
    for entry in os.scandir("/proc"):
        if not entry.name.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry.name}/stat").read_text()
        except OSError:
            continue
        # the command name (field 2) is in parentheses and may contain spaces
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        kids.setdefault(ppid, []).append(int(entry.name))
    return kids


def descendants(pid: int) -> list[int]:
    kids = children_map()
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        for c in sorted(kids.get(p, [])):
            out.append(c)
            todo.append(c)
    return out


def label(pid: int) -> str:
    """A short name: 'worker', 'resource_tracker' or the program's name."""
    try:
        cmd = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return "gone"
    if "resource_tracker" in cmd:
        return "resource_tracker"
    if "multiprocessing" in cmd and "spawn" in cmd:
        return "worker"
    return Path(cmd.split(" ", 1)[0]).name or "?"


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def write_config(root: Path, video: Path, calibration: Path, port: int, m: int | None) -> Path:
    tracker = f"[workers.tracker]\nM = {m}\n" if m else ""
    cfg = root / "config.toml"
    cfg.write_text(
        f"""# written by scripts/memory_soak.py
[person]
height_m = 1.72

[[cameras]]
name = "soak"
source = "{video}"
calibration = "{calibration}"
pace = true
loop = true

[storage]
database = "{root / "gaitwatch.db"}"

[api]
host = "127.0.0.1"
port = {port}
token_file = "{root / "api-token"}"

[workers]
count = 1
{tracker}"""
    )
    return cfg


def episode_counts(db: Path) -> dict[str, int]:
    """Episodes by status, read-only (the daemon writes the file meanwhile)."""
    if not db.exists():
        return {}
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
        try:
            rows = con.execute("SELECT status, count(*) FROM episodes GROUP BY status").fetchall()
        finally:
            con.close()
    except sqlite3.Error:
        return {}
    return {str(s): int(n) for s, n in rows}


def slope_mb_per_h(samples: list[tuple[float, float]]) -> float | None:
    """Least-squares slope of (seconds, MB) samples, in MB per hour."""
    if len(samples) < 3:
        return None
    n = len(samples)
    mt = sum(t for t, _ in samples) / n
    mv = sum(v for _, v in samples) / n
    den = sum((t - mt) ** 2 for t, _ in samples)
    if den == 0:
        return None
    return sum((t - mt) * (v - mv) for t, v in samples) / den * 3600.0


def summarise(series: dict[str, list[tuple[float, float, float]]], minutes: float) -> dict:
    """Per process: start/10 min/peak/end RSS (MB), peak HWM, second-half slope (MB/h)."""
    out: dict[str, Any] = {}
    for name, pts in series.items():
        if not pts:
            continue
        end_t = pts[-1][0]
        at10 = min(pts, key=lambda p: abs(p[0] - 600.0))
        at5 = min(pts, key=lambda p: abs(p[0] - 300.0))
        half = [(t, v) for t, v, _ in pts if t >= end_t / 2]
        s = slope_mb_per_h(half)
        # medians per 10 minutes: robust to the per-episode peaks a single sample can catch
        windows = [
            [v for t, v, _ in pts if k * 600.0 <= t < (k + 1) * 600.0]
            for k in range(int(end_t // 600.0) + 1)
        ]
        out[name] = {
            "start_mb": round(pts[0][1], 1),
            "at_5min_mb": round(at5[1], 1) if end_t >= 300 else None,
            "at_10min_mb": round(at10[1], 1) if end_t >= 600 else None,
            # the criterion: the end within 5 % of the value after the first 5 minutes
            "end_vs_5min_pct": round(100.0 * (pts[-1][1] / at5[1] - 1.0), 2)
            if end_t >= 300
            else None,
            "peak_mb": round(max(v for _, v, _ in pts), 1),
            "end_mb": round(pts[-1][1], 1),
            "hwm_mb": round(max(h for _, _, h in pts), 1),
            "samples": len(pts),
            "first_s": round(pts[0][0]),
            "last_s": round(end_t),
            "slope_mb_per_h_second_half": None if s is None else round(s, 2),
            "median_mb_per_10min": [round(statistics.median(w), 1) for w in windows if w],
        }
    return out


def summarise_pss(pss: dict[str, list[tuple[float, float]]]) -> dict[str, Any]:
    """Per process Pss (MB) after 5 minutes and at the end, and all processes' sum at the end."""
    out: dict[str, Any] = {}
    total_end = 0.0
    for name, pts in pss.items():
        at5 = min(pts, key=lambda p: abs(p[0] - 300.0))
        out[name] = {"at_5min_mb": round(at5[1], 1), "end_mb": round(pts[-1][1], 1)}
        total_end += pts[-1][1]
    out["total_end_mb"] = round(total_end, 1)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--minutes", type=float, default=60.0, help="how long to run (default 60)")
    ap.add_argument("--interval", type=float, default=30.0, help="seconds between samples")
    ap.add_argument("--seconds", type=float, default=12.0, help="length of the walk scene")
    ap.add_argument("--M", type=int, default=None, help="tracker particles per layer (default)")
    ap.add_argument("--dir", type=Path, default=None, help="working folder (default: a temp one)")
    ap.add_argument("--json", type=Path, default=None, help="also write the summary here")
    args = ap.parse_args()

    from gaitwatch.daemon.scene_files import demo_scene

    root = args.dir or Path(tempfile.mkdtemp(prefix="gaitwatch-soak-"))
    root.mkdir(parents=True, exist_ok=True)
    scene = demo_scene(root / "scene", seconds=args.seconds)
    port = free_port()
    cfg = write_config(root, scene.videos[0], scene.calibration, port, args.M)
    log = (root / "daemon.log").open("w")
    cmd = [sys.executable, "-m", "gaitwatch.daemon", "run", "--config", str(cfg)]
    daemon = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT)
    print(f"soak: daemon pid {daemon.pid}, folder {root}, API 127.0.0.1:{port}", flush=True)
    print(f"soak: {args.minutes:g} min, a sample every {args.interval:g} s", flush=True)

    names: dict[int, str] = {daemon.pid: "daemon"}
    series: dict[str, list[tuple[float, float, float]]] = {}
    pss: dict[str, list[tuple[float, float]]] = {}
    rows: list[dict[str, Any]] = []
    t0 = time.monotonic()
    end = t0 + args.minutes * 60.0
    stop = False

    def on_signal(*_: object) -> None:
        nonlocal stop
        stop = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        # the first sample one interval in: the daemon has started its workers and API by then
        time.sleep(min(args.interval, args.minutes * 60.0))
        while not stop:
            now = time.monotonic() - t0
            if daemon.poll() is not None:
                print(f"soak: the daemon exited with {daemon.returncode}", flush=True)
                break
            row: dict[str, Any] = {"t_s": round(now)}
            for pid in [daemon.pid, *descendants(daemon.pid)]:
                st = proc_status(pid)
                if st is None:
                    continue
                if pid not in names:
                    kind = label(pid)
                    k = sum(1 for n in names.values() if n.startswith(kind))
                    names[pid] = f"{kind}{'' if k == 0 else k + 1}"
                name = names[pid]
                rss, hwm = st["VmRSS"] / 1024, st.get("VmHWM", 0) / 1024
                series.setdefault(name, []).append((now, rss, hwm))
                row[name] = round(rss, 1)
                if "Pss" in st:
                    pss.setdefault(name, []).append((now, st["Pss"] / 1024))
            row["episodes"] = episode_counts(root / "gaitwatch.db")
            rows.append(row)
            procs = "  ".join(f"{k}={v}" for k, v in row.items() if k not in ("t_s", "episodes"))
            eps = sum(row["episodes"].values())
            print(f"{row['t_s']:>6} s  {procs}  episodes={eps} {row['episodes']}", flush=True)
            if time.monotonic() >= end:
                break
            wait = min(args.interval, end - time.monotonic())
            deadline = time.monotonic() + max(wait, 0.0)
            while not stop and time.monotonic() < deadline:
                time.sleep(min(1.0, deadline - time.monotonic() + 0.01))
    finally:
        if daemon.poll() is None:
            daemon.send_signal(signal.SIGTERM)
            try:
                daemon.wait(60)
            except subprocess.TimeoutExpired:
                daemon.kill()
                daemon.wait()
        log.close()

    summary = {
        "minutes": round((time.monotonic() - t0) / 60, 1),
        "interval_s": args.interval,
        "scene_s": args.seconds,
        "rss_mb": summarise(series, args.minutes),
        "pss_mb": summarise_pss(pss),
        "episodes": episode_counts(root / "gaitwatch.db"),
        "daemon_rc": daemon.returncode,
        "folder": str(root),
    }
    print("\nsoak table (RSS MB):")
    cols = list(series)
    print(f"{'t_s':>6}  " + "  ".join(f"{c:>16}" for c in cols) + "  episodes")
    for row in rows:
        cells = "  ".join(f"{row.get(c, '-')!s:>16}" for c in cols)
        print(f"{row['t_s']:>6}  {cells}  {sum(row['episodes'].values())}")
    line = json.dumps(summary)
    print(line)
    if args.json:
        args.json.write_text(line + "\n")
    return 0 if daemon.returncode in (0, -signal.SIGTERM) else 1


if __name__ == "__main__":
    sys.exit(main())
