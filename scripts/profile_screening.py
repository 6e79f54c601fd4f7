#!/usr/bin/env python3
"""What screening coarse and scoring fine (`TrackerConfig.screen_px`) saves: kernel and track.

Not part of the package; a measurement for issue 20. It renders the bench scene
(`gaitwatch.daemon.bench.make_scene`, a 10 s walk, 640x480, ``--setup`` side or two) and
segments it into memory once, then, alternating the configurations ``--rounds`` times in
one process:

* ``layer_us``: CPU microseconds a particle of one IPF layer's weights
  (`FrameObservation.weights`, the screen included) on the particles the next layer
  would weigh after ``--frames`` shipped tracked frames (the same particles for all);
* ``track_cpu_s``: CPU seconds of a whole `Tracker.track` of the walk (levelling,
  every stage, hindsight), and the error of its lower-body joints against the scene's
  truth is left to the bench and the harness.

Each configuration is a JSON object of `TrackerConfig` fields, as
``gaitwatch bench --config`` takes them. CPU times come from ``time.process_time``
(every thread of this process), so run it with ``NUMBA_NUM_THREADS=1``; the load
average is printed.

Usage::

    NUMBA_NUM_THREADS=1 .venv/bin/python scripts/profile_screening.py \\
        --configs '{}' '{"screen_px": 48}' '{"screen_px": 32}'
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
    ap.add_argument("--configs", nargs="+", default=["{}", '{"screen_px": 48}'])
    ap.add_argument("--setup", default="side", choices=["side", "two"])
    ap.add_argument("--rounds", type=int, default=3, help="alternations of the configurations")
    ap.add_argument("--frames", type=int, default=30, help="tracked frames before the snapshot")
    ap.add_argument("--seconds", type=float, default=10.0, help="length of the walk (bench: 10)")
    ap.add_argument("--no-track", action="store_true", help="time one layer only")
    args = ap.parse_args()

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from profile_tracker import segment_scene

    from gaitwatch.daemon.bench import bench_config
    from gaitwatch.tracker.config import TrackerConfig
    from gaitwatch.tracker.floor_level import level_cameras
    from gaitwatch.tracker.pipeline import SequenceTracker
    from gaitwatch.tracker.tracker import Tracker

    configs = {c: bench_config(fields=json.loads(c)) for c in args.configs}
    masks, cams, height = segment_scene(args.setup, args.seconds, 0)
    levelled = level_cameras(cams, masks, height, TrackerConfig()).cameras
    snap = SequenceTracker(levelled, height, TrackerConfig(), np.random.default_rng(0))
    tracked, index = 0, 0
    while tracked < args.frames and index < len(masks) - 1:
        tracked += snap.step(masks[index]) is not None
        index += 1
    frame, model, Q = masks[index], snap.model, snap.ipf.predict()

    layer: dict[str, list[float]] = {c: [] for c in configs}
    track: dict[str, list[float]] = {c: [] for c in configs}
    info: dict[str, dict[str, object]] = {}
    for _ in range(args.rounds):
        for name, cfg in configs.items():
            snap.config = cfg
            obs = snap.observe(frame)
            W = obs.weights(model, Q)  # compiled and warm
            t0 = time.process_time()
            for _ in range(5):
                obs.weights(model, Q)
            layer[name].append(1e6 * (time.process_time() - t0) / (5 * Q.shape[0]))
            info[name] = {"best_weight": float(W.max()), "scored": int(np.count_nonzero(W))}
            if args.no_track:
                continue
            t0 = time.process_time()
            res = Tracker(cfg).track(
                lambda: iter(masks), cams, height, 20.0, rng=np.random.default_rng(0)
            )
            track[name].append(time.process_time() - t0)
            n = sum(e is not None for e in res.estimates)
            info[name].update(frames=n, likelihoods_per_frame=round(res.likelihoods / max(n, 1)))
    out = {
        "uptime": os.getloadavg(),
        "threads": os.environ.get("NUMBA_NUM_THREADS", "all"),
        "setup": args.setup,
        "particles": int(Q.shape[0]),
        "by_config": {
            name: {
                "layer_us": round(statistics.median(layer[name]), 3),
                "layer_us_runs": [round(v, 3) for v in layer[name]],
                "track_cpu_s": round(statistics.median(track[name]), 3) if track[name] else None,
                "track_cpu_s_runs": [round(v, 3) for v in track[name]],
                **info[name],
            }
            for name in configs
        },
    }
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
