#!/usr/bin/env python3
"""Where a frame's segmentation goes, and whether its two MOG2 calls could be one.

Not part of the package; a measurement for issue 20. It renders the bench scene
(`gaitwatch.daemon.bench.make_scene`, a 10 s walk, 640x480, one camera), decodes it
into memory (the frames go no further than this process), then:

* ``parts_ms``: CPU milliseconds a frame of each part of `SilhouetteExtractor.apply`
  (resize to the working width, MOG2's detection, the clean-up, the walker's blob
  with its connected components, MOG2's learning, the full-size mask and its
  description), over ``--rounds`` passes alternating OpenCV's thread count (its
  default and 1), with a digest of the masks to show both give the same masks;
* ``merge``: MOG2 fed the same frames twice over, once as `_foreground` and
  `_learn` call it (``learningRate=0`` to detect, then the learning rate) and once
  learning alone: on how many frames the learning call's own mask differs from the
  detection's (when it never does, one call could give both).

Usage::

    .venv/bin/python scripts/profile_segmentation.py [--rounds 3]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np

PARTS = ("_to_work", "_foreground", "_clean", "_select", "_learn", "_full_mask")


def decoded_frames(seconds: float) -> list[np.ndarray]:
    from gaitwatch.daemon.bench import make_scene

    with tempfile.TemporaryDirectory(prefix="gaitwatch-profile-") as tmp:
        paths, _ = make_scene(Path(tmp), trial=None, setup="side", seconds=seconds, seed=0)
        cap = cv2.VideoCapture(str(paths.videos[0]))
        frames = []
        while True:
            ok, frame = cap.read()
            if not ok:
                break
            frames.append(frame)
        cap.release()
    return frames


def clocked(acc: dict[str, float], name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
    def wrapped(*args: Any, **kwargs: Any) -> Any:
        t0 = time.process_time()
        try:
            return fn(*args, **kwargs)
        finally:
            acc[name] = acc.get(name, 0.0) + time.process_time() - t0

    return wrapped


def parts(frames: list[np.ndarray], rounds: int) -> dict[str, Any]:
    from gaitwatch.tracker import silhouette

    acc: dict[str, float] = {}
    ext_cls = silhouette.SilhouetteExtractor
    for name in PARTS:
        setattr(ext_cls, name, clocked(acc, name, getattr(ext_cls, name)))
    silhouette.cv2 = _CountedCv2(acc)  # type: ignore[assignment]
    default = cv2.getNumThreads()
    out: dict[str, Any] = {}
    for _ in range(rounds):
        for threads in (default, 1):
            cv2.setNumThreads(threads)
            acc.clear()
            ext = ext_cls()
            digest = hashlib.sha256()
            t0 = time.process_time()
            for frame in frames:
                digest.update(np.packbits(ext.apply(frame)).tobytes())
            total = time.process_time() - t0
            run = {k: 1e3 * v / len(frames) for k, v in acc.items()}
            run["total"] = 1e3 * total / len(frames)
            key = f"cv2_threads_{threads}"
            out.setdefault(key, {"runs": [], "digests": set()})
            out[key]["runs"].append(run)
            out[key]["digests"].add(digest.hexdigest()[:16])
    cv2.setNumThreads(default)
    silhouette.cv2 = cv2  # type: ignore[assignment]
    result = {}
    for key, v in out.items():
        names = v["runs"][0].keys()
        result[key] = {
            "parts_ms": {
                n: round(statistics.median(r.get(n, 0.0) for r in v["runs"]), 3) for n in names
            },
            "total_ms_runs": [round(r["total"], 3) for r in v["runs"]],
            "mask_digests": sorted(v["digests"]),
        }
    return result


class _CountedCv2:
    """cv2 with the calls inside `_select` and `_learn` that matter clocked on their own."""

    def __init__(self, acc: dict[str, float]) -> None:
        self._acc = acc

    def __getattr__(self, name: str) -> Any:
        fn = getattr(cv2, name)
        if name in ("connectedComponentsWithStats", "resize", "morphologyEx"):
            return clocked(self._acc, f"cv2.{name}", fn)
        return fn


def merge(frames: list[np.ndarray]) -> dict[str, Any]:
    from gaitwatch.tracker.silhouette import SegmentationParams

    p = SegmentationParams()
    small = [
        cv2.resize(
            f,
            (p.work_width, round(f.shape[0] * p.work_width / f.shape[1])),
            interpolation=cv2.INTER_AREA,
        )
        for f in frames
    ]

    def mog() -> Any:
        return cv2.createBackgroundSubtractorMOG2(
            history=p.history, varThreshold=p.var_threshold, detectShadows=True
        )

    a, b = mog(), mog()
    differ = []
    for i, f in enumerate(small):
        if i == 0:
            a.apply(f, learningRate=1.0)
            b.apply(f, learningRate=1.0)
            continue
        rate = 1.0 / (i + 1) if i < p.warmup_frames else p.learning_rate
        detected = a.apply(f, learningRate=0.0)  # as _foreground
        a.apply(f, learningRate=rate)  # as _learn, with nobody frozen
        learnt = b.apply(f, learningRate=rate)
        differ.append(int(((detected == 255) != (learnt == 255)).sum()))
    return {
        "frames": len(differ),
        "frames_differing": sum(d > 0 for d in differ),
        "most_pixels_differing": max(differ) if differ else 0,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    ap.add_argument("--rounds", type=int, default=3, help="alternations of the thread counts")
    ap.add_argument("--seconds", type=float, default=10.0, help="length of the walk (bench: 10)")
    args = ap.parse_args()
    if args.rounds < 1:
        raise SystemExit(f"--rounds {args.rounds}: give a number of passes >= 1")
    frames = decoded_frames(args.seconds)
    out = {"frames": len(frames), "uptime_before": os.getloadavg()}
    out["parts"] = parts(frames, args.rounds)
    out["merge"] = merge(frames)
    out["uptime_after"] = os.getloadavg()
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
