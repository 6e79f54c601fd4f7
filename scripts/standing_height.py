"""Dev check: a motion-capture trial's standing height as the test scenes state it.

A person states their standing height. A walk never stands still, so the scenes
(`daemon.scene_files.mocap_scene_files`) take the head top's (plus the drawn hair's)
`STANDING_PERCENTILE` over the walk above the lowest foot point, where the legs are
nearly straight at mid-stance. This prints that, the walk's median (what the scenes
stated before) and, for the one subject recorded standing too (subject01's static
trial), the standing height the static trial shows:

    .venv/bin/python scripts/standing_height.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from gaitwatch.daemon.scene_files import STANDING_PERCENTILE, figure_tops  # noqa: E402
from gaitwatch.synth.mocap import load_trial  # noqa: E402
from gaitwatch.synth.scene import BodyShape  # noqa: E402
from gaitwatch.synth.scene_setups import (  # noqa: E402
    complete_points,
    estimate_height,
    walkway_walk,
)

MOCAP = REPO.parent / "shared" / "data" / "mocap"
TRIALS = (
    "motion_capture_walk.trc",
    "gaitkit_example_parkinson.json",
    "gaitkit_example_healthy.json",
    "gaitkit_example_stroke.json",
    "subject01_walk1.trc",
)


def main() -> int:
    if not MOCAP.is_dir():
        raise SystemExit(f"needs {MOCAP} beside the repository")
    print(f"{'trial':32s} {'median':>7s} {'p' + format(STANDING_PERCENTILE, 'g'):>7s}")
    for name in TRIALS:
        trial = load_trial(MOCAP / name)
        height = estimate_height(trial.points)
        walk = walkway_walk(trial.points, trial.fps, treadmill=trial.treadmill, fps_out=20.0,
                            height_m=height)  # fmt: skip
        tops = figure_tops(walk, BodyShape().scaled(height))
        median, standing = np.nanmedian(tops), np.nanpercentile(tops, STANDING_PERCENTILE)
        print(f"{name:32s} {median:7.3f} {standing:7.3f}")
    static = load_trial(MOCAP / "subject01_static.trc")
    height = estimate_height(static.points)
    tops = figure_tops(complete_points(static.points, height), BodyShape().scaled(height))
    print(f"{'subject01_static.trc (standing)':32s} {np.nanmedian(tops):7.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
