"""`gaitwatch analyze`: offline tracking and gait measurement of recorded videos."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

HELP = "segment, track (IPF) and measure synchronised videos; write JSON and/or .trc"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "videos",
        nargs="+",
        type=Path,
        metavar="VIDEO",
        help="one video per camera, in calibration order",
    )
    p.add_argument("--calib", type=Path, required=True, help="calibration TOML (spec section 2)")
    p.add_argument("--height", type=float, required=True, help="the person's height in metres")
    p.add_argument("--json", type=Path, help="write the result JSON here")
    p.add_argument("--trc", type=Path, help="write the tracked points as an OpenSim .trc here")
    p.add_argument("--fps", type=float, help="frame rate, when the video does not state it")
    p.add_argument(
        "--background",
        type=Path,
        action="append",
        help="an empty-room image per camera (repeat, in calibration order)",
    )
    p.add_argument("--seed", type=int, default=0, help="random seed of the particle filter")


def run(args: argparse.Namespace) -> int:
    import numpy as np
    from tqdm import tqdm

    from gaitwatch.daemon.offline import (
        AnalyzeError,
        analyze_videos,
        check_height,
        load_calibration_file,
        result_trajectories,
    )
    from gaitwatch.daemon.points_export import write_json, write_trc

    bar = None
    try:
        check_height(args.height)
        cameras = load_calibration_file(args.calib)
        bar = tqdm(total=0, unit="frame", disable=not sys.stderr.isatty(), desc="levelling")

        def level_progress(done: int, total: int) -> None:
            if total and bar.total != total:
                bar.total = total
            bar.update(done - bar.n)

        tracking = []

        def progress(done: int, total: int) -> None:
            if not tracking:  # the levelling pass is over: start again from 0
                tracking.append(True)
                bar.set_description("tracking", refresh=False)
                bar.reset(total=total or None)
            level_progress(done, total)

        result = analyze_videos(
            args.videos,
            cameras,
            args.height,
            fps=args.fps,
            backgrounds=args.background,
            progress=progress,
            level_progress=level_progress,
            rng=np.random.default_rng(args.seed),
        )
    except AnalyzeError as exc:
        print(f"gaitwatch analyze: {exc}", file=sys.stderr)
        return 2
    finally:
        if bar is not None:
            bar.close()
    if args.json:
        write_json(args.json, result)
    if args.trc:
        pts, idx = result_trajectories(result)
        write_trc(args.trc, pts, idx, result["fps"])
    summary = {
        "frames_read": result["frames_read"],
        "frames_tracked": len(result["frames"]),
        "episodes": result["episodes"],
    }
    print(json.dumps(summary, indent=1, default=lambda v: None))
    for line in explain(result):
        print(line, file=sys.stderr)
    return 0


def explain(result: dict[str, Any]) -> list[str]:
    """In words, for the person reading the terminal: which walks were measured, and why a
    walk or a parameter was not."""
    from gaitwatch.tracker.gait.reasons import DETAILS

    episodes = result["episodes"]
    if not episodes:
        return [
            f"no walk measured: the person was tracked in {len(result['frames'])} of "
            f"{result['frames_read']} frames, in no stretch of 1 s or more"
        ]
    lines = []
    for ep in episodes:
        where = f"frames {ep['start_frame']}-{ep['end_frame']}"
        if ep.get("status") == "unmeasurable":
            lines.append(f"{where}: gait not measurable: {ep.get('reason')}")
            continue
        nulls = ep.get("null_reasons") or {}
        lines.append(f"{where}: measured" + (f"; {len(nulls)} value(s) null:" if nulls else ""))
        by_reason: dict[str, list[str]] = {}
        for key, code in nulls.items():
            by_reason.setdefault(code, []).append(key)
        for code, keys in by_reason.items():
            lines.append(f"  {', '.join(keys)}: {DETAILS.get(code, code)}")
    return lines
