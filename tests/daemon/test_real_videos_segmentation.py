"""Episode detection on real footage with the clip's own background: one walk for sports2d."""

from __future__ import annotations

import tomllib

import cv2
import numpy as np

from gaitwatch.daemon.config import EpisodeConfig
from gaitwatch.daemon.episodes import EpisodeDetector
from gaitwatch.tracker.camera import parse_calibration
from gaitwatch.tracker.silhouette import SilhouetteExtractor, estimate_background


def _frames(path, last: int | None = None):
    cap = cv2.VideoCapture(str(path))
    i = 0
    while last is None or i <= last:
        ok, frame = cap.read()
        if not ok:
            break
        yield frame
        i += 1
    cap.release()


def test_sports2d_gives_one_walk_for_the_woman_only(shared_data) -> None:
    """The woman crosses over frames ~37-200; the jumper on the box and the flip (frames
    ~190-225) open no episode, and the flare and lost legs over the box do not split hers."""
    data = shared_data / "video-sports2d-demo"
    cam = parse_calibration(tomllib.loads((data / "Calib_demo.toml").read_text()))[0]
    # the clip's median background, as analyze makes it without --background
    picks = set(np.linspace(0, 229, 40).round().astype(int).tolist())
    small = [
        cv2.resize(f, (640, 360), interpolation=cv2.INTER_AREA)
        for i, f in enumerate(_frames(data / "demo.mp4"))
        if i in picks
    ]
    bg = cv2.resize(estimate_background(small), (cam.size[0], cam.size[1]))
    ext = SilhouetteExtractor(background=bg)
    det = EpisodeDetector([cam], EpisodeConfig())
    eps = []
    for i, frame in enumerate(_frames(data / "demo.mp4")):
        mask = ext.apply(frame)
        eps += det.update(i / 30.0, [mask], [ext.last])
    eps += det.flush("ended")
    assert len(eps) == 1, [(e.start * 30, e.end * 30) for e in eps]
    start, end = eps[0].start * 30, eps[0].end * 30
    # she enters whole by frame 60 and is gone by 205 (MediaPipe finds her on 54-200,
    # her body leaving the image on 186-202); the runner comes in at 203
    assert 30 <= start <= 60 and 140 <= end <= 205, (start, end)
    assert eps[0].duration_s >= EpisodeConfig().min_duration_s
