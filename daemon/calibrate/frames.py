"""Frames from a video file, a camera index or a stream URL, in memory only.

Calibration looks at frames and keeps only what it detects in them (corner
positions, silhouette extremes); no frame is ever written anywhere. A live
source has no end, so every reader takes a frame and a time budget.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

logger = logging.getLogger(__name__)

STREAM_PREFIXES = ("rtsp://", "rtsps://", "http://", "https://", "udp://", "tcp://")


class SourceError(RuntimeError):
    """A video source cannot be opened or read; the message names it and what to check."""


@dataclass(frozen=True)
class SourceInfo:
    """What is known about an opened source.

    Attributes
    ----------
    live : bool
        A camera or a stream (no end, no frame count).
    size : tuple[int, int]
        Frame width and height in pixels.
    fps : float
        Frames per second (0 when the source does not say).
    frame_count : int
        Frames in a file (0 for a live source or when unknown).
    """

    live: bool
    size: tuple[int, int]
    fps: float
    frame_count: int


def _target(source: str) -> tuple[str | int, bool]:
    """The `cv2.VideoCapture` argument for ``source`` and whether it is live."""
    s = source.strip()
    if s.isdigit():
        return int(s), True
    if s.startswith("/dev/video"):
        return s, True
    if s.lower().startswith(STREAM_PREFIXES):
        return s, True
    if not Path(s).exists():
        raise SourceError(
            f"{source}: no such video file (give a video path, a camera index such as 0, "
            f"/dev/video0, or an rtsp:// URL)"
        )
    if Path(s).is_dir():
        raise SourceError(f"{source}: is a folder, not a video file")
    return s, False


class FrameSource:
    """An opened source; iterate with `frames`. Close with `close` or a ``with`` block."""

    def __init__(self, source: str) -> None:
        self.name = source
        target, live = _target(source)
        self.cap = cv2.VideoCapture(target)
        if not self.cap.isOpened():
            self.cap.release()
            what = "camera or stream" if live else "video file (unknown format or damaged)"
            raise SourceError(f"{source}: OpenCV cannot open this {what}")
        w = int(self.cap.get(cv2.CAP_PROP_FRAME_WIDTH))
        h = int(self.cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        fps = float(self.cap.get(cv2.CAP_PROP_FPS) or 0.0)
        count = 0 if live else max(0, int(self.cap.get(cv2.CAP_PROP_FRAME_COUNT)))
        self.info = SourceInfo(live, (w, h), fps if np.isfinite(fps) else 0.0, count)

    def __enter__(self) -> FrameSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Release the capture device or file."""
        self.cap.release()

    def frames(
        self,
        *,
        step: int = 1,
        max_frames: int | None = None,
        max_seconds: float | None = None,
    ) -> Iterator[tuple[int, NDArray[np.uint8]]]:
        """Yield ``(index, frame)`` for every ``step``-th frame.

        Parameters
        ----------
        step : int
            Keep one frame in ``step`` (the others are grabbed, not decoded to
            BGR), because consecutive frames repeat the same view.
        max_frames : int, optional
            Stop after yielding this many frames.
        max_seconds : float, optional
            Stop after this much wall-clock time (what ends a live source).

        Raises
        ------
        SourceError
            When not a single frame can be read.
        """
        step = max(1, int(step))
        start = time.monotonic()
        index = -1
        yielded = 0
        while True:
            if max_frames is not None and yielded >= max_frames:
                return
            if max_seconds is not None and time.monotonic() - start > max_seconds:
                return
            index += 1
            if index % step:
                if not self.cap.grab():
                    break
                continue
            ok, frame = self.cap.read()
            if not ok or frame is None:
                break
            if (frame.shape[1], frame.shape[0]) != self.info.size:
                # Some backends report no size before the first frame.
                self.info = replace(self.info, size=(frame.shape[1], frame.shape[0]))
            yielded += 1
            yield index, np.asarray(frame, np.uint8)
        if yielded == 0:
            raise SourceError(f"{self.name}: opened, but no frame could be read from it")
        if self.info.live:
            logger.warning("%s: the stream ended after %d frames", self.name, index)


def auto_step(info: SourceInfo, per_second: float) -> int:
    """A frame step that looks at about ``per_second`` frames per second of video."""
    if info.fps <= 0:
        return 1
    return max(1, round(info.fps / per_second))
