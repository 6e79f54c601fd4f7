#!/usr/bin/env python3
"""Heel strikes and cadence of a side-view walk from a 2D landmark reference (issue 16).

A developer check beside ``scripts/compare_reference.py``: reads a reference
made by ``scripts/mediapipe_reference.py`` and finds each heel strike as a
maximum of the horizontal distance between the two heels (in a side view the
feet are furthest apart when the leading heel lands), so MediaPipe's
left/right flips do not matter. Prints the frames and the cadence (60 fps /
the mean interval). Runs with the project's .venv; MediaPipe is not needed.

Usage::

    .venv/bin/python scripts/reference_cadence.py REF.json [--frames A-B] [--prominence PX]

Sports2D (``--roi 0,480,1768,994``, the woman on frames 54-200)::

    .venv/bin/python scripts/reference_cadence.py /tmp/mp_demo.json --frames 54-200
    # heel strikes at frames 61, 80, 100, 117, 135, 154, 172, 191: cadence 96.9 steps/min
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np
from scipy.signal import find_peaks


def heel_strikes(frames: list[dict], prominence_px: float) -> list[int]:
    """Frame indices where the heels' horizontal separation peaks."""
    idx = np.array([f["index"] for f in frames])
    sep = np.array([abs(f["points"]["l_heel"][0] - f["points"]["r_heel"][0]) for f in frames])
    peaks, _ = find_peaks(sep, distance=8, prominence=prominence_px)
    return idx[peaks].tolist()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reference", help="JSON from scripts/mediapipe_reference.py")
    ap.add_argument("--frames", help="A-B: only these frames (inclusive)")
    ap.add_argument("--prominence", type=float, default=20.0, help="pixels (default 20)")
    args = ap.parse_args(argv)
    ref = json.load(open(args.reference))
    frames = [f for f in ref["frames"] if "l_heel" in f["points"] and "r_heel" in f["points"]]
    if args.frames:
        a, b = (int(v) for v in args.frames.split("-"))
        frames = [f for f in frames if a <= f["index"] <= b]
    strikes = heel_strikes(frames, args.prominence)
    print("heel strikes at frames", ", ".join(str(s) for s in strikes))
    if len(strikes) < 2:
        print("fewer than two heel strikes: no cadence", file=sys.stderr)
        return 1
    cadence = 60.0 * float(ref["fps"]) / float(np.mean(np.diff(strikes)))
    print(f"cadence {cadence:.1f} steps/min over {len(strikes)} heel strikes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
