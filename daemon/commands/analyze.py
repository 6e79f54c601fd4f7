"""`gaitwatch analyze`: offline tracking and gait measurement of recorded videos."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

HELP = "segment, track (IPF) and measure synchronised videos; write JSON and/or .trc"
#: A walker calibration looser than this (one sigma) is not used to measure gait: the
#: rendered side-view walk reads +-9.4 cm / 1.4 degrees (4 cm off in fact) and its gait
#: matches the true calibration's; sarwesh with a guessed --hfov 65 read +-34 cm / 4.3
#: degrees and a cadence of 155 steps/min for 107 (tests/daemon/test_analyze.py).
MAX_SIGMA_HEIGHT_M = 0.12
MAX_SIGMA_ANGLE_DEG = 2.5


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "videos",
        nargs="+",
        type=Path,
        metavar="VIDEO",
        help="one video per camera, in calibration order",
    )
    p.add_argument(
        "--calib",
        type=Path,
        help="calibration TOML (spec section 2) or Qualisys .qca.txt; without it, one video's "
        "camera is calibrated from the person walking (`gaitwatch calibrate walker`) and the "
        "calibration used is written beside the output",
    )
    p.add_argument("--focal", type=float, metavar="PX", help="without --calib: the focal length")
    p.add_argument("--hfov", type=float, metavar="DEG", help="without --calib: horizontal FOV")
    p.add_argument(
        "--distortions",
        "--dist",
        nargs="+",
        metavar="K",
        help="without --calib: the lens's known distortion, k1 [k2 [p1 p2 [k3]]] in OpenCV's "
        "order as in the calibration TOML (from `calibrate intrinsics`), e.g. --distortions "
        "-0.12 0.03; default none",
    )
    p.add_argument(
        "--height",
        type=float,
        required=True,
        help="the person's standing height in metres (shoes off, as a doctor measures it)",
    )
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
        if args.calib and args.distortions:
            # the file's own distortions are what its camera was calibrated with
            raise AnalyzeError(
                f"--distortions is for the walker calibration without --calib; {args.calib} "
                "holds the lens's distortions itself (edit its 'distortions' or drop --calib)"
            )
        cameras = load_calibration_file(args.calib) if args.calib else calibrate_from_walker(args)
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


def calibrate_from_walker(args: argparse.Namespace) -> list[Any]:
    """No calibration given: the camera's pose (and focal length) from the walker in the one
    video, said in words and written beside the output so the numbers can be traced."""
    from gaitwatch.daemon.calibrate import calibfile, walker
    from gaitwatch.daemon.calibrate.frames import SourceError
    from gaitwatch.daemon.offline import AnalyzeError

    if len(args.videos) != 1:
        raise AnalyzeError(
            f"{len(args.videos)} videos and no --calib: several cameras need their calibration "
            "(gaitwatch calibrate board / floor, or calibrate walker per camera)"
        )
    video = args.videos[0]
    try:
        dist = walker.parse_distortions(args.distortions) if args.distortions else None
    except ValueError as exc:
        raise AnalyzeError(str(exc)) from None
    try:
        cameras, report = walker.calibrate_from_video(
            video, args.height, args.focal, args.hfov, dist=dist
        )
    except (walker.WalkerRefused, SourceError, ValueError) as exc:
        raise AnalyzeError(
            f"no --calib, and the walker cannot calibrate the camera: {exc}"
        ) from None
    sigma = report.result.sigma
    loose = sigma["height_m"] > MAX_SIGMA_HEIGHT_M
    loose = loose or max(sigma["pitch_deg"], sigma["roll_deg"]) > MAX_SIGMA_ANGLE_DEG
    if loose:
        # a camera this uncertain gives gait numbers that look plausible and are not
        raise AnalyzeError(
            f"no --calib, and the walk calibrates the camera too loosely to measure gait "
            f"({report.text}; wanted within {100 * MAX_SIGMA_HEIGHT_M:.0f} cm and "
            f"{MAX_SIGMA_ANGLE_DEG:g} degrees): calibrate the camera (gaitwatch calibrate "
            "board / floor) and give --calib, or film a longer walk with the whole body in view"
        )
    out = calibration_path(args)
    calibfile.save(
        out,
        cameras,
        comments=[f"calibrated from the walker in {video} by gaitwatch analyze", report.text],
        meta=walker.metadata(report, args.height),
    )
    print(
        f"no --calib: calibrated from the walker: {report.text}; written to {out}", file=sys.stderr
    )
    return cameras


def calibration_path(args: argparse.Namespace) -> Path:
    """Beside the JSON (or .trc) output, else beside the video: NAME.calib.toml."""
    out = args.json or args.trc
    if out is not None:
        return Path(out).with_name(Path(out).stem + ".calib.toml")
    video = Path(args.videos[0])
    return Path.cwd() / (video.stem + ".calib.toml")


def explain(result: dict[str, Any]) -> list[str]:
    """In words, for the person reading the terminal: which walks were measured, and why a
    walk or a parameter was not."""
    from gaitwatch.tracker.gait.reasons import DETAILS

    episodes = result["episodes"]
    if not episodes:
        return [
            f"no walk measured: the person was tracked in {len(result['frames'])} of "
            f"{result['frames_read']} frames, but in no walking bout of 1 s or more (a bout "
            "ends at a gap over 0.5 s and where the estimate leaps faster than anyone walks)"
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
