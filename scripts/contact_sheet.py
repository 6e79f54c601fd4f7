#!/usr/bin/env python3
"""Contact sheets of a video's frames, for annotating gait events by eye (a dev tool).

Each tile is one frame, downscaled, with its frame number printed on it. With
``--legs`` a tile is a crop around the lower body that follows the person
(the pixels that differ from the clip's temporal median), so heel strikes
can be read frame by frame. Sheets are written only outside the repository
(meant for /tmp): the product never writes a frame to disk, and no frame
belongs in the repo. Made for issue 16's manual ground truth of sarwesh.

Usage::

    .venv/bin/python scripts/contact_sheet.py VIDEO --out /tmp/sheet.png [--legs] \
        [--first 0] [--last 134] [--cols 6] [--tile-width 320]

With more tiles than ``--per-sheet``, several sheets are written
(``sheet_00.png``, ``sheet_01.png``, ...).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

REPO_ROOT = Path(__file__).resolve().parents[1]


def read_frames(video: Path) -> list[np.ndarray]:
    """Every decoded frame of ``video`` (BGR uint8)."""
    cap = cv2.VideoCapture(str(video))
    if not cap.isOpened():
        raise SystemExit(f"{video}: cannot open it as a video")
    frames = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        frames.append(frame)
    cap.release()
    if not frames:
        raise SystemExit(f"{video}: no frame could be decoded")
    return frames


def person_box(frame: np.ndarray, background: np.ndarray) -> tuple[int, int, int, int] | None:
    """(x0, y0, x1, y1) of the largest blob that differs from the background, or None."""
    diff = cv2.absdiff(frame, background).max(axis=2)
    mask = (diff > 40).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((5, 5), np.uint8))
    n, _, stats, _ = cv2.connectedComponentsWithStats(mask)
    if n <= 1:
        return None
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    x, y, w, h = stats[k, :4]
    return int(x), int(y), int(x + w), int(y + h)


def legs_crop(
    frame: np.ndarray, box: tuple[int, int, int, int] | None, part: float = 0.5
) -> np.ndarray:
    """The lowest ``part`` of the person's box plus a margin (the frame's bottom if no box)."""
    H, W = frame.shape[:2]
    if box is None:
        return frame[int(H * (1 - part)) :]
    x0, y0, x1, y1 = box
    top = y1 - int((y1 - y0) * part)
    cx = (x0 + x1) // 2
    half = max(250, (x1 - x0) // 2 + 60)  # a fixed union box is wide already
    return frame[max(0, top - 20) : H, max(0, cx - half) : min(W, cx + half)]


def tile(img: np.ndarray, width: int, height: int, label: str) -> np.ndarray:
    """``img`` fitted into a ``width`` x ``height`` tile with ``label`` printed top-left."""
    h, w = img.shape[:2]
    s = min(width / w, height / h)
    small = cv2.resize(img, (max(1, int(w * s)), max(1, int(h * s))), interpolation=cv2.INTER_AREA)
    out = np.full((height, width, 3), 255, np.uint8)
    out[: small.shape[0], : small.shape[1]] = small
    cv2.putText(out, label, (4, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(out, label, (4, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 255), 1, cv2.LINE_AA)
    cv2.rectangle(out, (0, 0), (width - 1, height - 1), (128, 128, 128), 1)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("video", type=Path)
    ap.add_argument("--out", type=Path, required=True, help="PNG path outside the repository")
    ap.add_argument("--legs", action="store_true", help="crop the lower body, following the person")
    ap.add_argument("--feet", action="store_true", help="crop the feet, following the person")
    ap.add_argument(
        "--fixed", action="store_true",
        help="with --legs/--feet: one crop for all tiles (the union of the person's boxes), "
        "so a planted foot stands still from tile to tile",
    )  # fmt: skip
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--last", type=int, default=None)
    ap.add_argument("--step", type=int, default=1)
    ap.add_argument("--cols", type=int, default=6)
    ap.add_argument("--tile-width", type=int, default=320)
    ap.add_argument("--per-sheet", type=int, default=36)
    args = ap.parse_args(argv)
    out = args.out.resolve()
    if out.is_relative_to(REPO_ROOT):
        raise SystemExit(f"{out} is inside the repository: write sheets to /tmp")
    frames = read_frames(args.video)
    last = len(frames) - 1 if args.last is None else min(args.last, len(frames) - 1)
    idx = list(range(max(0, args.first), last + 1, max(1, args.step)))
    H, W = frames[0].shape[:2]
    if args.legs or args.feet:
        part = 0.2 if args.feet else 0.5
        bg = np.median(np.stack(frames), axis=0).astype(np.uint8)
        boxes = [person_box(frames[i], bg) for i in idx]
        if args.fixed and any(b is not None for b in boxes):
            b = np.array([b for b in boxes if b is not None])
            union = (int(b[:, 0].min()), int(b[:, 1].min()), int(b[:, 2].max()), int(b[:, 3].max()))
            boxes = [union] * len(idx)
        crops = [legs_crop(frames[i], box, part) for i, box in zip(idx, boxes, strict=True)]
        th = int(args.tile_width * (0.4 if args.feet else 0.75))
    else:
        crops = [frames[i] for i in idx]
        th = int(args.tile_width * H / W)
    tiles = [tile(c, args.tile_width, th, str(i)) for c, i in zip(crops, idx, strict=True)]
    chunks = [tiles[k : k + args.per_sheet] for k in range(0, len(tiles), args.per_sheet)]
    for n, chunk in enumerate(chunks):
        rows = []
        for r in range(0, len(chunk), args.cols):
            row = chunk[r : r + args.cols]
            row += [np.full_like(row[0], 255)] * (args.cols - len(row))
            rows.append(np.hstack(row))
        sheet = np.vstack(rows)
        path = out if len(chunks) == 1 else out.with_name(f"{out.stem}_{n:02d}{out.suffix}")
        # privacy-ok: a developer's contact sheet of a test video, refused inside the repo
        if not cv2.imwrite(str(path), sheet):
            raise SystemExit(f"{path}: could not write the sheet")
        print(
            f"{path}: frames {idx[n * args.per_sheet]}..{idx[n * args.per_sheet + len(chunk) - 1]}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
