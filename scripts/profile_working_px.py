#!/usr/bin/env python3
"""What the working resolution (`TrackerConfig.target_px`) costs: the kernel and the tracking.

Not part of the package; a measurement for issue 20. It renders the bench scene
(`gaitwatch.daemon.bench.make_scene`, a 10 s walk, 640x480, one camera) and segments it into
memory once, then, alternating the resolutions ``--rounds`` times in one process:

* ``kernel_us``: CPU microseconds a particle of the fused likelihood kernel
  (`render.weigh_counts`) on the particles the next IPF layer would weigh after
  ``--frames`` tracked frames, with the silhouette scaled so the person is
  ``target_px`` tall (the same particles for every resolution);
* ``track_cpu_s``: CPU seconds of a whole `Tracker.track` of the walk
  (levelling, every stage, hindsight) with that resolution, and its likelihoods
  a frame, so the tracking's share that does not scale with pixels is seen.

CPU times come from ``time.process_time`` (every thread of this process), so
run it with ``NUMBA_NUM_THREADS=1`` for the work itself; ``uptime`` is printed.

Usage::

    NUMBA_NUM_THREADS=1 .venv/bin/python scripts/profile_working_px.py --px 96 80 64 48
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--px", type=float, nargs="+", default=[96.0, 80.0, 64.0, 48.0])
    ap.add_argument("--rounds", type=int, default=3, help="alternations of the resolutions")
    ap.add_argument("--frames", type=int, default=30, help="tracked frames before the snapshot")
    ap.add_argument("--seconds", type=float, default=10.0, help="length of the walk (bench: 10)")
    ap.add_argument("--no-track", action="store_true", help="time the kernel only")
    args = ap.parse_args()
    if any(p <= 8 for p in args.px):
        raise SystemExit(f"--px {args.px}: give person heights in pixels, > 8")

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from profile_tracker import segment_scene

    from gaitwatch.tracker import render
    from gaitwatch.tracker.config import TrackerConfig
    from gaitwatch.tracker.floor_level import level_cameras
    from gaitwatch.tracker.likelihood import FrameObservation
    from gaitwatch.tracker.pipeline import SequenceTracker
    from gaitwatch.tracker.tracker import Tracker

    masks, cams, height = segment_scene("side", args.seconds, 0)
    # the particles the next IPF layer would weigh after a shipped (96 px) track of the
    # first frames, as scripts/profile_kernel.py takes them; weighed at every resolution
    levelled = level_cameras(cams, masks, height, TrackerConfig()).cameras
    snap = SequenceTracker(levelled, height, TrackerConfig(), np.random.default_rng(0))
    tracked, index = 0, 0
    while tracked < args.frames and index < len(masks) - 1:
        tracked += snap.step(masks[index]) is not None
        index += 1
    frame, model, Q = masks[index], snap.model, snap.ipf.predict()
    P, ia, ib, rA, rB = model.capsule_points(Q)
    P = np.ascontiguousarray(P)

    kernel: dict[float, list[float]] = {p: [] for p in args.px}
    track: dict[float, list[float]] = {p: [] for p in args.px}
    info: dict[float, dict[str, object]] = {}
    for _ in range(args.rounds):
        for px in args.px:
            obs = FrameObservation.from_masks(frame, levelled, px)
            pv = obs.packed
            render.weigh_counts(pv, P, ia, ib, rA, rB)  # compiled and warm
            t0 = time.process_time()
            for _ in range(5):
                render.weigh_counts(pv, P, ia, ib, rA, rB)
            kernel[px].append(1e6 * (time.process_time() - t0) / (5 * Q.shape[0]))
            info[px] = {
                "working_image": list(obs.views[0].mask.shape),
                "silhouette_rows": float(obs.views[0].mask.any(axis=1).sum()),
            }
            if args.no_track:
                continue
            cfg = TrackerConfig(target_px=px)
            t0 = time.process_time()
            res = Tracker(cfg).track(
                lambda: iter(masks), cams, height, 20.0, rng=np.random.default_rng(0)
            )
            track[px].append(time.process_time() - t0)
            n = sum(e is not None for e in res.estimates)
            info[px].update(frames=n, likelihoods_per_frame=round(res.likelihoods / max(n, 1)))
    out = {
        "uptime": os.getloadavg(),
        "threads": os.environ.get("NUMBA_NUM_THREADS", "all"),
        "particles": int(Q.shape[0]),
        "by_px": {
            f"{px:g}": {
                "kernel_us": round(statistics.median(kernel[px]), 3),
                "kernel_us_runs": [round(v, 3) for v in kernel[px]],
                "track_cpu_s": round(statistics.median(track[px]), 3) if track[px] else None,
                "track_cpu_s_runs": [round(v, 3) for v in track[px]],
                **info[px],
            }
            for px in args.px
        },
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
