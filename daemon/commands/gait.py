"""`gaitwatch gait`: the gait parameters (spec section 5) of a points file, as JSON on stdout.

Reads the ``gaitwatch analyze`` JSON (``frames[*].points``, ``fps``), an
OpenSim ``.trc`` from any motion-capture system (marker names mapped by
`gaitwatch.synth.mocap.MARKER_ALIASES`), a ``.bvh`` or a gaitkit landmark
``.json``, so a clinician can compare our numbers with their lab's.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path
from typing import Any

logger = logging.getLogger(__name__)

HELP = "gait parameters of a points file (analyze JSON, OpenSim .trc, .bvh) as JSON"

EXIT_ERROR = 1


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("points", type=Path, metavar="POINTS", help="analyze .json, .trc or .bvh file")
    p.add_argument(
        "--steps",
        action="store_true",
        help="also print the per-step and per-stride rows, the events and the bouts",
    )
    p.add_argument(
        "--belt-speed",
        type=float,
        metavar="M/S",
        help="treadmill belt speed: gives speed and lengths on a treadmill",
    )
    mode = p.add_mutually_exclusive_group()
    mode.add_argument(
        "--treadmill",
        dest="treadmill",
        action="store_const",
        const=True,
        help="treat the trial as treadmill walking (default: detected)",
    )
    mode.add_argument("--overground", dest="treadmill", action="store_const", const=False,
                      help="treat the trial as overground walking (default: detected)")  # fmt: skip
    p.add_argument(
        "--static",
        type=Path,
        metavar="TRC",
        help="static .trc to calibrate knee/ankle centres (default: <prefix>_static.trc beside it)",
    )
    p.add_argument("--indent", type=int, default=2, help="JSON indentation (0: one line)")


def _fail(message: str) -> int:
    print(f"gaitwatch gait: {message}", file=sys.stderr)
    return EXIT_ERROR


def run(args: argparse.Namespace) -> int:
    from gaitwatch.synth.mocap import MocapError, load_trial
    from gaitwatch.tracker.gait import analyze_gait

    path: Path = args.points
    if not path.is_file():
        return _fail(f"{path}: no such file")
    if args.belt_speed is not None and not (0.0 < args.belt_speed < 5.0):
        return _fail(f"--belt-speed {args.belt_speed}: give the belt speed in m/s (0-5)")
    if args.static is not None and not args.static.is_file():
        return _fail(f"--static {args.static}: no such file")
    try:
        trial = load_trial(path, static=args.static)
    except MocapError as exc:
        return _fail(str(exc))
    if trial.n_frames == 0:
        return _fail(f"{path}: no frames")

    def measure(sl: slice) -> Any:
        pts = {k: v[sl] for k, v in trial.points.items()}
        w = None if trial.weights is None else trial.weights[sl]
        return analyze_gait(
            pts, trial.fps, weights=w, belt_speed_mps=args.belt_speed, treadmill=args.treadmill
        )

    try:
        result = measure(slice(None))
    except ValueError as exc:
        return _fail(f"{path}: {exc}")
    out: dict[str, Any] = {
        "file": str(path),
        "name": trial.name,
        "fps": trial.fps,
        "frames": trial.n_frames,
        "treadmill": result.treadmill,
        "gait": result.parameters,
        "notes": trial.notes + result.notes,
        "null_reasons": result.null_reasons,
        "verdict": result.verdict,
    }
    if args.steps:
        d = result.to_dict()
        for key in ("steps", "strides", "events", "bouts"):
            out[key] = d[key]
    episodes = _episodes(path) if path.suffix.lower() == ".json" else []
    if episodes:
        first = _first_index(path)
        rows = []
        for ep in episodes:
            a, b = int(ep["start_frame"]) - first, int(ep["end_frame"]) - first + 1
            a, b = max(0, a), min(trial.n_frames, b)
            if b - a < 2:
                continue
            rows.append({
                "start_frame": int(ep["start_frame"]), "end_frame": int(ep["end_frame"]),
                "gait": measure(slice(a, b)).parameters,
            })  # fmt: skip
        out["episodes"] = rows
    print(json.dumps(out, indent=args.indent or None, allow_nan=False, default=_json_default))
    if result.parameters["steps"] == 0:
        logger.warning("no complete step found in %s", path)
    return 0


def _json_default(o: Any) -> Any:
    try:
        return float(o)
    except (TypeError, ValueError):
        return str(o)


def _episodes(path: Path) -> list[dict[str, Any]]:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError):
        return []
    eps = doc.get("episodes") if isinstance(doc, dict) else None
    if not isinstance(eps, list):
        return []
    return [e for e in eps if isinstance(e, dict) and {"start_frame", "end_frame"} <= set(e)]


def _first_index(path: Path) -> int:
    doc = json.loads(path.read_text(encoding="utf-8"))
    frames = doc.get("frames") or []
    return min((int(f.get("index", k)) for k, f in enumerate(frames)), default=0)
