#!/usr/bin/env python3
"""Write a video's per-pixel temporal median as a background image (a dev tool, not the product).

For clips where the person is in view from the first frame (issue 16's
sarwesh walk), ``gaitwatch analyze --background`` needs an empty-scene image;
the median over frames is one when the person crosses most of the view. The
image is written only where ``--out`` says, meant for /tmp, never the repo.

Usage::

    .venv/bin/python scripts/median_background.py VIDEO --out /tmp/bg.png [--step 1]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np


def median_background(video: Path, step: int = 1) -> np.ndarray:
    """Per-pixel median (uint8, BGR) of every ``step``-th frame of ``video``."""
    cap = cv2.VideoCapture(str(video))
    if not cap.isOpened():
        raise SystemExit(f"{video}: cannot open it as a video")
    frames = []
    i = 0
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        if i % step == 0:
            frames.append(frame)
        i += 1
    cap.release()
    if not frames:
        raise SystemExit(f"{video}: no frame could be decoded")
    return np.median(np.stack(frames), axis=0).astype(np.uint8)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("video", type=Path)
    ap.add_argument("--out", type=Path, required=True, help="image path (outside the repo)")
    ap.add_argument("--step", type=int, default=1, help="use every n-th frame")
    args = ap.parse_args(argv)
    out = args.out.resolve()
    if out.is_relative_to(Path(__file__).resolve().parents[1]):
        raise SystemExit(f"{args.out} is inside the repository: write the image to /tmp")
    bg = median_background(args.video, max(1, args.step))
    # privacy-ok: a developer's image of a test video, refused inside the repository
    if not cv2.imwrite(str(out), bg):
        raise SystemExit(f"{args.out}: could not write the image")
    print(f"{args.out}: {bg.shape[1]}x{bg.shape[0]} median background")
    return 0


if __name__ == "__main__":
    sys.exit(main())
