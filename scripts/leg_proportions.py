"""Dev check: how the mocap trials' legs differ from the body model's, and what a model with
the trial's leg length would do on the harness.

The model's thigh and shank are Winter's 0.245 H and 0.246 H of the stated height; each
trial's drawn figure has its own (from its markers). ``--table`` prints both per trial;
``--scale S`` tracks a harness cell with the model's thigh and shank scaled by S (the trunk
shortened by as much, so the standing height stays) and prints its row; its
``overlap_mean`` (the estimates' mean Nc / (Nc + Ns + Nm)) says whether the likelihood
could choose S itself.

    .venv/bin/python scripts/leg_proportions.py --table
    .venv/bin/python scripts/leg_proportions.py --trial motion_capture_walk.trc --setup two \\
        --seed 6 --scale 0.95 [--target-px 192]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "scripts"))

import evaluate as harness  # noqa: E402

from gaitwatch.tracker import TrackerConfig, body_model  # noqa: E402

TRIALS = ("normative", "motion_capture_walk.trc", "gaitkit_example_parkinson.json")


def proportions(trial: str) -> dict[str, float]:
    """The drawn figure's median thigh, shank and hip height as fractions of its height."""
    _, truth = harness.scene(harness.Run(trial, "plain", "two", 6))
    p, H = truth["points"], float(truth["height_m"])

    def length(a: str, b: str) -> float:
        return float(np.nanmedian(np.linalg.norm(p[a] - p[b], axis=1))) / H

    return {
        "height_m": H,
        "thigh_H": (length("l_hip", "l_knee") + length("r_hip", "r_knee")) / 2,
        "shank_H": (length("l_knee", "l_ankle") + length("r_knee", "r_ankle")) / 2,
    }


def scale_legs(scale: float) -> None:
    """Make every body model's thigh and shank ``scale`` times Winter's, trunk compensating."""
    original = body_model.BodyShape.from_height.__func__  # type: ignore[attr-defined]

    def from_height(cls, height_m, limb_girth=1.0, torso_girth=1.0):  # type: ignore[no-untyped-def]
        s = original(cls, height_m, limb_girth, torso_girth)
        legs = s.thigh + s.shank
        return dataclasses.replace(
            s, thigh=s.thigh * scale, shank=s.shank * scale, trunk=s.trunk + legs * (1 - scale)
        )

    body_model.BodyShape.from_height = classmethod(from_height)  # type: ignore[method-assign]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--table", action="store_true", help="the trials' leg proportions")
    ap.add_argument("--trial", default="motion_capture_walk.trc")
    ap.add_argument("--variant", default="plain")
    ap.add_argument("--setup", default="two")
    ap.add_argument("--seed", type=int, default=6)
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument(
        "--target-px", type=float, default=None, help="the working resolution (default: shipped)"
    )
    args = ap.parse_args()
    if args.table:
        print("model: thigh 0.245 H, shank 0.246 H")
        for trial in TRIALS:
            print(trial, json.dumps({k: round(v, 3) for k, v in proportions(trial).items()}))
        return 0
    scale_legs(args.scale)
    run = harness.Run(args.trial, args.variant, args.setup, args.seed)
    config = TrackerConfig() if args.target_px is None else TrackerConfig(target_px=args.target_px)
    row = harness.evaluate(run, config, 2.0)
    print(json.dumps({"scale": args.scale, **row}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
