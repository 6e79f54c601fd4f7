"""Dev check: each stride's speed against the truth, by the angle it was walked to the camera's ray.

Reads runs kept by ``scripts/evaluate.py --keep-tracking DIR`` and prints, per run, the
strides of its longest bout: the tracker's stride speed, the scene's own (the truth's
sacrum over the same heel strikes), the angle between the walked direction and the lone
camera's ray to the walker (90: across the view, 0: toward or away from it), from the
truth and from the tracked path, and the distance. The gait's end-on rule
(`gaitwatch.tracker.gait.end_on`) was read off this table with ``--without-rule``
(every stride's speed); with the rule, the speeds it leaves out print as None.

    .venv/bin/python scripts/evaluate.py --setups corner --trials normative \\
        motion_capture_walk.trc gaitkit_example_parkinson.json --seeds 6 7 8 9 \\
        --keep-tracking /tmp/kept
    .venv/bin/python scripts/stride_angles.py /tmp/kept/*corner*.pkl [--without-rule]
"""

from __future__ import annotations

import argparse
import pickle
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "scripts"))

import evaluate as harness  # noqa: E402

from gaitwatch.tracker.gait import end_on  # noqa: E402
from gaitwatch.tracker.gait.end_on import walk_to_ray_deg  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("kept", type=Path, nargs="+", help="files of --keep-tracking")
    ap.add_argument("--without-rule", action="store_true", help="keep every stride's speed")
    args = ap.parse_args()
    if args.without_rule:
        end_on.END_ON_DEG = 0.0  # no walk is within 0 degrees of the ray: nothing left out
    for path in sorted(args.kept):
        with path.open("rb") as fh:
            stored = pickle.load(fh)  # noqa: S301 - the harness's own files
        row, track = stored["row"], stored["track"]
        _, truth = harness.scene(
            harness.Run(row["trial"], row["variant"], row["setup"], row["seed"])
        )
        true_sacrum = truth["points"]["sacrum"]
        points, _ = track.trajectories()
        center = track.cameras[0].center
        bouts = track.bouts()
        if not bouts:
            print(path.name, "no bout")
            continue
        b = max(bouts, key=lambda b: b.last - b.first)
        print(f"{path.name}: speed error {row['gait_error']['speed_mps']}")
        fps = track.fps
        for s in b.gait.strides:
            a, c = b.first + s["start_s"] * fps, b.first + s["end_s"] * fps
            ia, ic = int(round(a)), int(round(c))
            true_v = float(np.linalg.norm(true_sacrum[ic, :2] - true_sacrum[ia, :2])) / s["time_s"]
            mid = 0.5 * (a + c)
            seen = walk_to_ray_deg(true_sacrum, center, mid, fps)
            tracked = walk_to_ray_deg(points["sacrum"], center, mid, fps)
            dist = float(np.linalg.norm(true_sacrum[int(round(mid)), :2] - center[:2]))
            v = s["speed_mps"]
            err = "" if v is None else f"{100 * (v / true_v - 1):+6.1f} %"
            print(
                f"  {s['start_s']:5.2f}-{s['end_s']:5.2f} s  speed {v}  true {true_v:.3f} {err}"
                f"  walk to ray {seen:4.0f} deg (tracked {tracked:4.0f})  {dist:.1f} m"
                if seen is not None and tracked is not None
                else f"  {s['start_s']:5.2f}-{s['end_s']:5.2f} s  speed {v}  true {true_v:.3f}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
