#!/usr/bin/env python3
"""2D landmark reference of a real video from MediaPipe Pose (a developer check, issue 16).

MediaPipe is never a dependency of gaitwatch nor of its test install: this
script runs in a virtual environment of its own and imports nothing of
gaitwatch. Set that environment up once (MediaPipe 0.10.14 ships its pose
model inside the wheel, so it runs offline, on CPU)::

    python3 -m venv /tmp/mpvenv
    /tmp/mpvenv/bin/pip install mediapipe==0.10.14 opencv-python-headless 'numpy<2'

then::

    /tmp/mpvenv/bin/python scripts/mediapipe_reference.py VIDEO --out /tmp/ref.json \
        [--roi X0,Y0,X1,Y1] [--min-detection 0.5]

It runs the legacy ``mp.solutions.pose.Pose`` (``model_complexity=1``,
``static_image_mode=False``: detect once, then track) on every frame and
writes, per frame where a pose was found, the pixel coordinates (u, v) and
MediaPipe's visibility of the nose, shoulders, hips, knees, ankles, heels and
foot indices, as JSON. Pixels are MediaPipe's normalised coordinates times
the image width and height. ``--roi`` runs the model on a crop (for a clip
with several people, where the legacy solution follows only one) and maps
the landmarks back to the whole image. The JSON is a reference, not a golden
file: it is written outside the repository (refused inside it), and no frame
or image is written anywhere. ``scripts/compare_reference.py`` scores an
``analyze`` output against it.

MediaPipe's left/right are the person's own, as guessed by a network that
often flips them in a side view; the comparison is swap-tolerant for that.

The real videos of ``../shared/data`` (issue 16)::

    /tmp/mpvenv/bin/python scripts/mediapipe_reference.py \
        ../shared/data/video-sideview-walk-sarwesh/sarwesh.mp4 --out /tmp/mp_sarwesh.json
    # the whole frame gives the jumper on the box; the walker is below row 480
    /tmp/mpvenv/bin/python scripts/mediapipe_reference.py \
        ../shared/data/video-sports2d-demo/demo.mp4 --roi 0,480,1768,994 --out /tmp/mp_demo.json

The first finds a pose on all 135 frames; the second finds the walking woman
on frames 54-200 and the runner from frame 203 (compare with ``--frames 54-200``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import cv2

REPO = Path(__file__).resolve().parents[1]

# MediaPipe Pose landmark indices (mp.solutions.pose.PoseLandmark) kept in the reference
LANDMARKS: dict[str, int] = {
    "nose": 0,
    "l_shoulder": 11,
    "r_shoulder": 12,
    "l_hip": 23,
    "r_hip": 24,
    "l_knee": 25,
    "r_knee": 26,
    "l_ankle": 27,
    "r_ankle": 28,
    "l_heel": 29,
    "r_heel": 30,
    "l_foot_index": 31,
    "r_foot_index": 32,
}


def parse_roi(text: str | None, size: tuple[int, int]) -> tuple[int, int, int, int] | None:
    """``X0,Y0,X1,Y1`` in pixels, clipped to the image; None when not given."""
    if text is None:
        return None
    try:
        x0, y0, x1, y1 = (int(round(float(p))) for p in text.split(","))
    except ValueError:
        raise SystemExit(f"--roi {text!r}: expected four numbers X0,Y0,X1,Y1 in pixels") from None
    w, h = size
    x0, x1 = max(0, x0), min(w, x1)
    y0, y1 = max(0, y0), min(h, y1)
    if x1 - x0 < 32 or y1 - y0 < 32:
        raise SystemExit(
            f"--roi {text!r}: the crop inside the {w}x{h} image is under 32 px a side; "
            "give X0 < X1 and Y0 < Y1 inside the image"
        )
    return x0, y0, x1, y1


def check_out(path: Path) -> Path:
    """The output path, refused inside the repository (a reference is never a golden file)."""
    out = path.resolve()
    if out == REPO or REPO in out.parents:
        raise SystemExit(
            f"--out {path}: inside the repository {REPO}; write the reference outside it, "
            "for example under /tmp"
        )
    if not out.parent.is_dir():
        raise SystemExit(f"--out {path}: folder {out.parent} does not exist")
    return out


def run(video: Path, roi_text: str | None, min_detection: float) -> dict:
    """MediaPipe Pose over every frame of ``video``; the reference document."""
    import mediapipe as mp  # the separate venv's; imported here so --help works without it

    cap = cv2.VideoCapture(str(video))
    if not cap.isOpened():
        raise SystemExit(f"video {video}: OpenCV cannot open it (not a video, or an unknown codec)")
    size = (int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
    fps = float(cap.get(cv2.CAP_PROP_FPS))
    roi = parse_roi(roi_text, size)
    x0, y0, x1, y1 = roi if roi else (0, 0, *size)
    cw, ch = x1 - x0, y1 - y0
    frames: list[dict] = []
    index = 0
    t0 = time.perf_counter()
    with mp.solutions.pose.Pose(
        static_image_mode=False,
        model_complexity=1,
        smooth_landmarks=True,
        enable_segmentation=False,
        min_detection_confidence=min_detection,
        min_tracking_confidence=0.5,
    ) as pose:
        while True:
            ok, bgr = cap.read()
            if not ok:
                break
            rgb = cv2.cvtColor(bgr[y0:y1, x0:x1], cv2.COLOR_BGR2RGB)
            res = pose.process(rgb)
            if res.pose_landmarks is not None:
                lm = res.pose_landmarks.landmark
                points = {
                    name: [
                        round(x0 + lm[i].x * cw, 2),
                        round(y0 + lm[i].y * ch, 2),
                        round(lm[i].visibility, 4),
                    ]
                    for name, i in LANDMARKS.items()
                }
                frames.append({"index": index, "points": points})
            index += 1
    cap.release()
    return {
        "version": 1,
        "tool": "mediapipe.solutions.pose",
        "mediapipe_version": mp.__version__,
        "model_complexity": 1,
        "static_image_mode": False,
        "min_detection_confidence": min_detection,
        "video": str(video),
        "size": list(size),
        "fps": fps,
        "roi": list(roi) if roi else None,
        "frames_read": index,
        "frames_detected": len(frames),
        "seconds": round(time.perf_counter() - t0, 1),
        "point_format": "[u_px, v_px, visibility]",
        "landmarks": list(LANDMARKS),
        "frames": frames,
    }


def main(argv: list[str]) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("video", type=Path)
    ap.add_argument("--out", type=Path, required=True, help="JSON to write, outside the repo")
    ap.add_argument("--roi", help="X0,Y0,X1,Y1: run the model on this crop only")
    ap.add_argument(
        "--min-detection",
        type=float,
        default=0.5,
        help="MediaPipe's min_detection_confidence (default 0.5)",
    )
    args = ap.parse_args(argv)
    if not args.video.is_file():
        raise SystemExit(f"video {args.video}: no such file")
    out = check_out(args.out)
    doc = run(args.video, args.roi, args.min_detection)
    tmp = out.with_name(out.name + ".part")
    tmp.write_text(json.dumps(doc))
    tmp.replace(out)  # whole or nothing
    print(
        f"{out}: {doc['frames_detected']}/{doc['frames_read']} frames with a pose "
        f"({doc['seconds']} s)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
