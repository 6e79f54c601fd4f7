#!/usr/bin/env python3
"""cProfile of `analyze_videos` on the bench walk, warm: where an episode's seconds go.

Not part of the package; a measurement for issue 20. It renders the bench
scene (`daemon.bench.make_scene`, the built-in or mocap walk, 10 s, one side
view) into a temporary folder, runs `analyze_videos` once untimed (loading the
compiled kernels) and once under cProfile, and prints the analysis's own
split (`timings`) and the profile's top functions by cumulative time.
Numba functions are charged as one call each.

Usage::

    .venv/bin/python scripts/profile_analyze.py [--setup two] [--paper] [--top 40]
"""

from __future__ import annotations

import argparse
import cProfile
import json
import logging
import pstats
import tempfile
import time
from pathlib import Path

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--setup", choices=("side", "two"), default="side")
    ap.add_argument("--paper", action="store_true", help="the paper's configuration")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--top", type=int, default=40, help="functions to list")
    ap.add_argument("--sort", default="cumulative", help="pstats order (cumulative, tottime)")
    args = ap.parse_args()

    from gaitwatch.daemon.bench import bench_config, make_scene
    from gaitwatch.daemon.offline import analyze_videos, load_calibration_file
    from gaitwatch.daemon.scene_files import read_ground_truth

    logging.disable(logging.WARNING)
    cfg = bench_config(paper=args.paper)
    with tempfile.TemporaryDirectory(prefix="gaitwatch-profile-") as tmp:
        paths, _ = make_scene(Path(tmp), trial=None, setup=args.setup, seconds=args.seconds, seed=0)
        cams = load_calibration_file(paths.calibration)
        height = float(read_ground_truth(paths.ground_truth).get("height_m") or 1.72)

        def run(timings: dict[str, float] | None = None) -> None:
            analyze_videos(
                paths.videos, cams, height, tracker_config=cfg,
                rng=np.random.default_rng(0), timings=timings,
            )  # fmt: skip

        run()  # loads the kernels
        timings: dict[str, float] = {}
        prof = cProfile.Profile()
        t0 = time.perf_counter()
        prof.enable()
        run(timings)
        prof.disable()
        timings["total_s"] = time.perf_counter() - t0
    print(json.dumps({k: round(v, 4) for k, v in sorted(timings.items())}))
    pstats.Stats(prof).sort_stats(args.sort).print_stats(args.top)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
