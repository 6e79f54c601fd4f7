"""A camera that stops delivering frames in the middle of a walk, then comes back.

The camera is a real video file played at its frame rate behind the capture's
`VideoSource` interface, as OpenCV shows a USB camera: live (arrival times, reconnection
with back-off), it stops delivering after `DROP_AFTER` frames (the cable pulled in the
middle of the walk), cannot be opened until the test plugs it back in, then delivers the
whole walk once more and is gone for good. Everything else is the real daemon: capture,
segmentation, episodes, a worker process with the tracker, SQLite, the HTTP API.

Episodes offered must equal episodes stored: the walk cut by the drop gets its row while
the camera is still down (a daemon killed or a power cut during the outage loses
nothing), ``/health`` says what happened, and the daemon measures the next walk.
"""

from __future__ import annotations

import sqlite3
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import httpx
import numpy as np
import pytest
from daemon_scene import write_walk_video
from numpy.typing import NDArray

from gaitwatch.daemon import app as daemon_app
from gaitwatch.daemon.app import Daemon
from gaitwatch.daemon.capture import RECONNECTING, RUNNING
from gaitwatch.daemon.config import load_config

pytestmark = pytest.mark.slow

FPS = 20.0
WALK_FRAMES = 100  # write_walk_video's 5 s at 20 fps
DROP_AFTER = 60  # frames of the first pass: the walker is in the middle of the room


class DroppingCamera:
    """A live camera playing ``video`` at ``fps``, unplugged after ``drop_after`` frames.

    Pass 0 delivers ``drop_after`` frames, then reads fail; ``open`` fails until
    ``plugged_in`` is set; pass 1 delivers the whole file, then the camera is gone.
    """

    live = True

    def __init__(self, video: Path, drop_after: int, fps: float) -> None:
        self.video, self.drop_after, self.period = video, drop_after, 1.0 / fps
        self.plugged_in = threading.Event()
        self.passes = 0  # passes that ended in a drop
        self.delivered = 0  # frames delivered, all passes
        self.dropped_at: float | None = None  # time.time() of the first failed read
        self._cap: cv2.VideoCapture | None = None
        self._n = 0
        self._next = 0.0

    def open(self) -> bool:
        self.release()
        if self.passes >= 2 or (self.passes == 1 and not self.plugged_in.is_set()):
            return False
        cap = cv2.VideoCapture(str(self.video))
        if not cap.isOpened():
            return False
        self._cap, self._n, self._next = cap, 0, time.monotonic()
        return True

    def read(self) -> tuple[bool, NDArray[np.uint8] | None]:
        if self._cap is None:
            return False, None
        ok, image = (False, None) if self._cut() else self._cap.read()
        if not ok or image is None:
            self.passes += 1
            if self.dropped_at is None:
                self.dropped_at = time.time()
            self.release()
            return False, None
        # a camera's frame clock: one frame every period, whatever the reader does
        self._next += self.period
        wait = self._next - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        self._n += 1
        self.delivered += 1
        return True, np.asarray(image, np.uint8)

    def _cut(self) -> bool:
        return self.passes == 0 and self._n >= self.drop_after

    def fps(self) -> float | None:
        return 1.0 / self.period

    def remaining(self) -> bool:
        return False

    def frames_left(self) -> int:
        return 0

    def release(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None


def _rows(db: Path, sql: str) -> list[tuple[Any, ...]]:
    if not db.exists():
        return []
    con = sqlite3.connect(f"file:{db}?mode=ro", uri=True)
    try:
        return con.execute(sql).fetchall()
    except sqlite3.OperationalError:  # the schema is not there yet
        return []
    finally:
        con.close()


def _until(what: str, ok: Callable[[], bool], timeout_s: float, why: Callable[[], Any]) -> None:
    """Wait (bounded) for a condition the daemon must reach; fail saying which and why."""
    deadline = time.monotonic() + timeout_s
    while not ok():
        if time.monotonic() > deadline:
            pytest.fail(f"not within {timeout_s:.0f} s: {what}; {why()}")
        time.sleep(0.05)


def test_camera_dropping_mid_walk_loses_no_walk_and_the_daemon_goes_on(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    video, calib, _ = write_walk_video(tmp_path, seconds=5.0, name="walk", seed=1)
    camera = DroppingCamera(video, DROP_AFTER, FPS)
    # the daemon opens every camera through OpenCVSource: this one instead
    monkeypatch.setattr(daemon_app, "OpenCVSource", lambda source: camera)
    state = tmp_path / "state"
    cfg = tmp_path / "config.toml"
    cfg.write_text(
        f'[person]\nheight_m = 1.72\n\n[[cameras]]\nname = "hallway"\nsource = "/dev/video7"\n'
        f'calibration = "{calib}"\n\n[storage]\ndatabase = "{state / "gaitwatch.db"}"\n\n'
        f'[api]\nport = 0\ntoken_file = "{state / "api-token"}"\n'
    )
    db = state / "gaitwatch.db"
    daemon = Daemon(load_config(cfg))
    daemon.start()
    try:
        capture = daemon.captures[0]
        _until("the camera dropped", lambda: capture.state == RECONNECTING, 60, daemon.health)
        assert camera.delivered == DROP_AFTER and daemon.detector is not None
        # the walk in progress is offered and gets its row while the camera is still down
        _until(
            "the walk cut by the drop stored while the camera is down",
            lambda: daemon.episodes_seen == 1 and len(_rows(db, "SELECT id FROM episodes")) == 1,
            60,
            lambda: (daemon.episodes_seen, daemon.detector and daemon.detector.in_episode),
        )
        assert not daemon.detector.in_episode
        # retried with back-off (1 s, then 2 s, ...), each attempt counted
        _until("a reconnection tried", lambda: capture.stats.reconnects >= 1, 30, daemon.health)
        down = httpx.get(f"{daemon.api.url}/health").json()
        assert down["status"] == "degraded"
        (cam,) = down["cameras"]
        assert cam["state"] == "reconnecting" and cam["reconnects"] >= 1
        assert _dropped_words(cam["error"]), cam
        assert cam["frames"] == DROP_AFTER

        camera.plugged_in.set()  # back: the whole walk once more, then gone for good
        _until("the camera came back", lambda: capture.state == RUNNING, 60, daemon.health)
        _until(
            "both walks stored",
            lambda: (
                camera.passes == 2
                and daemon.episodes_seen == 2
                and not daemon.detector.in_episode
                and len(_rows(db, "SELECT id FROM episodes WHERE status != 'processing'")) == 2
            ),
            300,
            lambda: (camera.passes, daemon.episodes_seen, _rows(db, "SELECT * FROM episodes")),
        )
        health = httpx.get(f"{daemon.api.url}/health").json()
        seen, processed = daemon.episodes_seen, daemon.frames_processed
    finally:
        daemon.stop()
    (cam,) = health["cameras"]
    # the second drop: down again, and the first one's count and words are still there
    assert cam["state"] == "reconnecting" and cam["reconnects"] >= 2
    assert _dropped_words(cam["error"]), cam
    assert cam["frames"] == DROP_AFTER + WALK_FRAMES == camera.delivered
    assert processed + cam["dropped"] == cam["frames"]  # every frame segmented or counted
    rows = _rows(db, "SELECT status, reason, start_utc, end_utc FROM episodes ORDER BY start_utc")
    assert len(rows) == seen == 2, rows
    (cut_status, cut_reason, _, cut_end), (status, reason, _, _) = rows
    assert cut_status in ("measured", "unmeasurable", "too_short"), rows
    # an unmeasured walk says why (a walk cut too short by the drop: that the camera stopped)
    assert cut_status == "measured" or cut_reason, rows
    if cut_status == "too_short":
        assert "cut short: the camera stopped delivering frames" in cut_reason, rows
    # the cut walk ends before the drop (no frame of the second pass was joined to it)
    assert camera.dropped_at is not None
    assert _epoch(cut_end) <= camera.dropped_at
    assert status == "measured", reason  # the whole walk after the camera came back


def _dropped_words(error: str | None) -> bool:
    """The camera's error says it stopped, or that it cannot be opened again (and is retried)."""
    return error is not None and (
        "stopped delivering frames" in error or "cannot open the source, retried" in error
    )


def _epoch(stored: str) -> float:
    from gaitwatch.storage.types import parse_utc

    return parse_utc(stored).timestamp()
