"""Dev check: the bench scene's lower-body error frame by frame, with the cameras that see it.

The bench reports one mean (`gaitwatch bench --setup two`: 0.295 m); this shows where it
comes from: the frames both cameras see, those one sees alone at the room's ends, and those
where the person has left both images.

    .venv/bin/python scripts/bench_frames.py --setup two [--every 4] [--config '{...}']
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from gaitwatch.daemon.bench import DEFAULT_SECONDS, make_scene  # noqa: E402
from gaitwatch.daemon.offline import (  # noqa: E402
    analyze_videos,
    load_calibration_file,
    result_trajectories,
)
from gaitwatch.daemon.scene_files import read_ground_truth  # noqa: E402
from gaitwatch.synth.accuracy import lower_body_error  # noqa: E402
from gaitwatch.tracker import TrackerConfig  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--setup", choices=["side", "two"], default="two")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--every", type=int, default=4, help="print every n-th frame")
    ap.add_argument("--config", type=json.loads, default={}, help="TrackerConfig fields as JSON")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="gaitwatch-bench-frames-") as tmp:
        paths, source = make_scene(
            Path(tmp), trial=None, setup=args.setup, seconds=DEFAULT_SECONDS, seed=args.seed
        )
        truth = read_ground_truth(paths.ground_truth)
        cams = load_calibration_file(paths.calibration)
        result = analyze_videos(
            paths.videos, cams, float(truth.get("height_m") or 1.72),
            tracker_config=TrackerConfig(**args.config), rng=np.random.default_rng(args.seed),
        )  # fmt: skip
    true_pts = truth["points"]
    n = next(iter(true_pts.values())).shape[0]
    tracked_pts, idx = result_trajectories(result)
    est = {k: np.full((n, 3), np.nan) for k in true_pts}
    for k, v in tracked_pts.items():
        est[k][idx] = v
    err = lower_body_error(est, true_pts, allow_swap=len(cams) == 1)
    seen = np.zeros((n, len(cams)), bool)  # the true sacrum inside each camera's image
    for j, cam in enumerate(cams):
        uv = cam.project(np.nan_to_num(true_pts["sacrum"], nan=1e6))
        w, h = cam.size
        seen[:, j] = (uv[:, 0] > 0) & (uv[:, 0] < w) & (uv[:, 1] > 0) & (uv[:, 1] < h)
    print(f"{source}, {len(cams)} camera(s)")
    print("frame, error (m), true and tracked root (x, y), seen by")
    for i in range(0, n, max(args.every, 1)):
        if np.isfinite(err[i]):
            t, e = true_pts["sacrum"][i, :2], est["sacrum"][i, :2]
            print(f"{i:4d} {err[i]:.3f}  ({t[0]:+.2f}, {t[1]:+.2f})  ({e[0]:+.2f}, {e[1]:+.2f})  "
                  f"{seen[i].astype(int).tolist()}")  # fmt: skip
    tracked = np.isfinite(err)
    for k in range(len(cams) + 1):
        rows = tracked & (seen.sum(axis=1) == k)
        if rows.any():
            print(f"seen by {k} camera(s): {rows.sum()} frames, mean {np.mean(err[rows]):.3f} m")
    print(f"all tracked frames: {tracked.sum()}, mean {np.nanmean(err):.3f} m")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
