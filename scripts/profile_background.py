#!/usr/bin/env python3
"""The clip background's medians: numpy's float32 version against the compiled one, alternating.

Not part of the package; a measurement for issue 20. It samples each video
as `daemon.offline.clip_backgrounds` does (50 frames spread over the clip,
at most 640 px wide; held in memory only), then calls the numpy version that
`estimate_background` was before (``reference`` in tests/tracker/test_background.py)
and `silhouette.estimate_background` in turn, ``--rounds`` times, and prints
per video one JSON line: whether both gave the same bytes (colour and grey),
and the median wall and CPU seconds of each. Without videos it renders the
bench scene (`daemon.bench.make_scene`) into a temporary folder.

Usage::

    .venv/bin/python scripts/profile_background.py
    .venv/bin/python scripts/profile_background.py ../shared/data/video-sports2d-demo/demo.mp4
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def samples(video: Path) -> list[np.ndarray]:
    """50 frames spread over the clip, at most 640 px wide, as clip_backgrounds takes them."""
    from gaitwatch.daemon.offline import BACKGROUND_SAMPLES, BACKGROUND_WIDTH

    cap = cv2.VideoCapture(str(video))
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
    wanted = set(np.linspace(0, max(n - 1, 0), BACKGROUND_SAMPLES).round().astype(int))
    out = []
    for i in range(n):
        ok, frame = cap.read()
        if not ok:
            break
        if i in wanted:
            s = min(1.0, BACKGROUND_WIDTH / frame.shape[1])
            size = (round(frame.shape[1] * s), round(frame.shape[0] * s))
            out.append(cv2.resize(frame, size, interpolation=cv2.INTER_AREA))
    cap.release()
    if len(out) < 3:
        raise SystemExit(f"{video}: fewer than 3 frames could be read")
    return out


def measure(video: Path, rounds: int) -> dict[str, object]:
    sys.path.insert(0, str(ROOT / "tests" / "tracker"))
    from test_background import reference

    from gaitwatch.tracker.silhouette import estimate_background

    frames = samples(video)
    grey = [f[..., 1].copy() for f in frames]
    same = bool(np.array_equal(reference(frames, 30.0, 3), estimate_background(frames)))
    same_grey = bool(np.array_equal(reference(grey, 30.0, 3), estimate_background(grey)))
    times: dict[str, tuple[list[float], list[float]]] = {"numpy": ([], []), "compiled": ([], [])}
    for _ in range(rounds):
        for name, fn in (
            ("numpy", lambda: reference(frames, 30.0, 3)),
            ("compiled", lambda: estimate_background(frames)),
        ):
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            times[name][0].append(time.perf_counter() - t0)
            times[name][1].append(time.process_time() - c0)
    wall = {k: statistics.median(v[0]) for k, v in times.items()}
    cpu = {k: statistics.median(v[1]) for k, v in times.items()}
    return {
        "video": str(video),
        "samples": [len(frames), *frames[0].shape],
        "same_bytes": same,
        "same_bytes_grey": same_grey,
        "wall_s": {k: round(v, 3) for k, v in wall.items()},
        "cpu_s": {k: round(v, 3) for k, v in cpu.items()},
        "cpu_ratio": round(cpu["compiled"] / cpu["numpy"], 3),
        "rounds": rounds,
        "loadavg": [round(x, 2) for x in os.getloadavg()],
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("videos", nargs="*", type=Path, help="videos (default: the bench scene)")
    ap.add_argument("--rounds", type=int, default=5, help="alternations of the two versions")
    args = ap.parse_args()
    if args.rounds < 1:
        raise SystemExit(f"--rounds {args.rounds}: give at least 1")
    missing = [str(v) for v in args.videos if not v.is_file()]
    if missing:
        raise SystemExit(f"no such video: {', '.join(missing)}")
    with tempfile.TemporaryDirectory(prefix="gaitwatch-bg-") as tmp:
        videos = list(args.videos)
        if not videos:
            from gaitwatch.daemon.bench import make_scene

            paths, _ = make_scene(Path(tmp), trial=None, setup="side", seconds=10.0, seed=0)
            videos = list(paths.videos)
        for video in videos:
            print(json.dumps(measure(video, args.rounds)), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
