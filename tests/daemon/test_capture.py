"""Capture threads on real video files and sources that fail; frame queue and pairing."""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from daemon_scene import write_walk_video

from gaitwatch.daemon.capture import (
    ENDED,
    ERROR,
    RECONNECTING,
    CameraCapture,
    Frame,
    FramePairer,
    FrameQueue,
    OpenCVSource,
    source_kind,
)


def _drain(cap: CameraCapture, q: FrameQueue, timeout: float = 20.0) -> list[Frame]:
    """Collect frames until the capture thread ends."""
    out: list[Frame] = []
    cap.start()
    while cap.is_alive() or len(q):
        f = q.get(timeout=0.05)
        if f is not None:
            out.append(f)
    cap.join(timeout)
    return out


@pytest.fixture(scope="module")
def walk_video(tmp_path_factory: pytest.TempPathFactory) -> Path:
    video, _, _ = write_walk_video(tmp_path_factory.mktemp("cap"), seconds=2.0, fps=20.0)
    return video


def test_source_kinds() -> None:
    assert source_kind(0) == "device" and source_kind("2") == "device"
    assert source_kind("/dev/video0") == "device"
    assert source_kind("rtsp://127.0.0.1:8554/cam") == "stream"
    assert source_kind("http://127.0.0.1/mjpg") == "stream"
    assert source_kind("/tmp/walk.mp4") == "file"


def test_file_replay_delivers_every_frame_then_ends(walk_video: Path) -> None:
    q = FrameQueue(2)  # smaller than the file: an unpaced replay must wait, not drop
    cap = CameraCapture(
        0, "hall", OpenCVSource(str(walk_video)), q, pace=False, clock=lambda: 1000.0
    )
    frames = _drain(cap, q)
    assert [f.index for f in frames] == list(range(40))
    assert frames[0].image.shape == (240, 320, 3)
    # media time: frame i at t0 + i / fps whatever the replay speed
    assert np.allclose([f.t for f in frames], 1000.0 + np.arange(40) / 20.0)
    st = cap.status()
    assert st["state"] == ENDED and st["frames"] == 40 and st["dropped"] == 0
    assert st["fps"] == pytest.approx(20.0)


def test_paced_replay_drops_oldest_when_nobody_reads(walk_video: Path) -> None:
    # paced files and live sources never wait for the reader: the oldest frame goes
    q2 = FrameQueue(3)
    paced = CameraCapture(0, "hall", OpenCVSource(str(walk_video)), q2, pace=True)
    paced.start()
    paced.join(10)
    assert paced.status()["state"] == ENDED
    assert len(q2) == 3 and q2.dropped == 37
    assert [f.index for f in (q2.get(), q2.get(), q2.get())] == [37, 38, 39]


def test_corrupt_frames_are_skipped_and_counted(walk_video: Path, tmp_path: Path) -> None:
    data = bytearray(walk_video.read_bytes())
    starts = [i for i in range(len(data) - 1) if data[i] == 0xFF and data[i + 1] == 0xD8]
    assert len(starts) >= 40
    for k in (10, 11, 12):  # wipe the JPEG headers of three frames in the middle
        data[starts[k] : starts[k] + 700] = bytes(700)
    bad = tmp_path / "corrupt.avi"
    bad.write_bytes(bytes(data))
    q = FrameQueue(64)
    cap = CameraCapture(0, "hall", OpenCVSource(str(bad)), q, pace=False)
    frames = _drain(cap, q)
    st = cap.status()
    assert st["state"] == ENDED
    assert st["corrupt"] == 3 and st["frames"] == 37 == len(frames)
    # the undecodable frames kept their time slots
    assert [f.index for f in frames][9:11] == [9, 13]


def test_missing_file_is_an_error(tmp_path: Path) -> None:
    q = FrameQueue(4)
    cap = CameraCapture(0, "hall", OpenCVSource(str(tmp_path / "nope.mp4")), q)
    _drain(cap, q)
    st = cap.status()
    assert st["state"] == ERROR and "cannot open" in st["error"]


def test_file_that_is_not_a_video_is_an_error(tmp_path: Path) -> None:
    junk = tmp_path / "notes.mp4"
    junk.write_text("this is not a video\n" * 100)
    q = FrameQueue(4)
    cap = CameraCapture(0, "hall", OpenCVSource(str(junk)), q)
    _drain(cap, q)
    assert cap.status()["state"] == ERROR


def test_live_source_that_fails_is_retried_with_backoff() -> None:
    q = FrameQueue(4)
    cap = CameraCapture(
        0, "door", OpenCVSource("/dev/video-gaitwatch-absent"), q, backoff=(0.01, 0.04)
    )
    cap.start()
    try:
        done = threading.Event()
        while not done.wait(0.02):
            if cap.status()["reconnects"] >= 4:
                break
        st = cap.status()
        assert st["state"] == RECONNECTING and st["reconnects"] >= 4
        assert cap.is_alive()  # a live camera is never given up
    finally:
        cap.stop()
        cap.join(5)
    assert not cap.is_alive()


def _frame(cam: int, i: int, t: float) -> Frame:
    return Frame(cam, i, t, np.zeros((2, 2, 3), np.uint8))


def test_queue_drops_oldest() -> None:
    q = FrameQueue(2)
    for i in range(5):
        q.put(_frame(0, i, float(i)))
    assert q.dropped == 3 and [q.get().index, q.get().index] == [3, 4]
    assert q.get() is None


def test_pairer_matches_frames_by_timestamp() -> None:
    a, b = FrameQueue(10), FrameQueue(10)
    for i in range(5):
        a.put(_frame(0, i, 10.0 + 0.05 * i))
    # camera b started one frame later and runs 4 ms behind
    for i in range(4):
        b.put(_frame(1, i, 10.05 + 0.05 * i + 0.004))
    pairer = FramePairer([a, b], tolerance=0.02)
    sets = []
    while (s := pairer.next(timeout=0.05)) is not None:
        sets.append(s)
    assert [(s[0].index, s[1].index) for s in sets] == [(1, 0), (2, 1), (3, 2), (4, 3)]
    assert pairer.unpaired == 1


class _MjpegCamera:
    """A real HTTP MJPEG camera on loopback that drops each connection after `per_connection`."""

    def __init__(self, per_connection: int) -> None:
        from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

        import cv2

        jpegs = [
            cv2.imencode(".jpg", np.full((120, 160, 3), 40 + 5 * i, np.uint8))[1].tobytes()
            for i in range(per_connection)
        ]
        self.connections = 0
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args: object) -> None:
                pass

            def do_GET(self) -> None:
                outer.connections += 1
                self.send_response(200)
                self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                self.end_headers()
                try:
                    for j in jpegs:
                        head = b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n"
                        self.wfile.write(head % len(j) + j + b"\r\n")
                        time.sleep(0.01)
                except (BrokenPipeError, ConnectionResetError):
                    pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.url = f"http://127.0.0.1:{self.server.server_address[1]}/stream.mjpg"
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.server.shutdown()
        self.server.server_close()


def test_http_camera_that_drops_is_reopened() -> None:
    cam = _MjpegCamera(per_connection=15)
    q = FrameQueue(100)
    cap = CameraCapture(0, "door", OpenCVSource(cam.url), q, backoff=(0.05, 0.2))
    cap.start()
    try:
        deadline = time.monotonic() + 30
        while cap.status()["frames"] < 31 and time.monotonic() < deadline:
            time.sleep(0.02)
        st = cap.status()
        assert st["frames"] >= 31 and st["reconnects"] >= 2 and cam.connections >= 3
        frames = []
        while (f := q.get()) is not None:
            frames.append(f)
        # each connection restarts the frame index; arrival times only grow
        assert [f.index for f in frames[:16]] == list(range(15)) + [0]
        assert all(b.t >= a.t for a, b in zip(frames, frames[1:], strict=False))
        cam.close()  # the camera goes away for good: reconnecting, never given up
        deadline = time.monotonic() + 30
        while cap.status()["state"] != RECONNECTING and time.monotonic() < deadline:
            time.sleep(0.02)
        assert cap.status()["state"] == RECONNECTING and cap.is_alive()
    finally:
        cap.stop()
        cap.join(10)
        cam.close()


def _take(cap: CameraCapture, q: FrameQueue, n: int, timeout: float = 30.0) -> list[Frame]:
    """The first ``n`` frames of a capture that may never end (a looping file), then stop it."""
    out: list[Frame] = []
    cap.start()
    deadline = time.monotonic() + timeout
    try:
        while len(out) < n and time.monotonic() < deadline and (cap.is_alive() or len(q)):
            f = q.get(timeout=0.05)
            if f is not None:
                out.append(f)
    finally:
        cap.stop()
        cap.join(10)
    return out


def test_looping_file_plays_again_with_time_going_on(walk_video: Path) -> None:
    q = FrameQueue(2)  # unpaced: the reader waits for room, so no frame is lost
    cap = CameraCapture(
        0, "hall", OpenCVSource(str(walk_video)), q, pace=False, loop=True, clock=lambda: 1000.0
    )
    frames = _take(cap, q, 100)  # two and a half passes of the 40-frame file
    assert len(frames) == 100
    # media time continues across the end of the file: one frame period per frame, no reset
    assert np.allclose([f.t for f in frames], 1000.0 + np.arange(100) / 20.0)
    assert np.all(np.diff([f.t for f in frames]) > 0)
    # the frame number counts within a pass; the same frame of each pass is the same picture
    assert [f.index for f in frames] == [i % 40 for i in range(100)]
    assert np.array_equal(frames[5].image, frames[45].image)
    assert np.array_equal(frames[5].image, frames[85].image)
    assert not np.array_equal(frames[5].image, frames[25].image)  # the walker moved
    st = cap.status()
    assert st["loops"] == 2 and st["state"] == "running" and st["dropped"] == 0
    assert not cap.is_alive()  # stop() ends a looping file


def test_looping_cameras_stay_paired_across_passes(tmp_path: Path) -> None:
    from daemon_scene import write_walk_videos

    from gaitwatch.synth.scene_setups import side_view

    cams = [side_view((320, 240), name="a"), side_view((320, 240), name="b", distance_m=5.0)]
    videos, _ = write_walk_videos(tmp_path, cams, seconds=1.0, fps=20.0)
    queues = [FrameQueue(4), FrameQueue(4)]
    caps = [
        CameraCapture(
            i, f"c{i}", OpenCVSource(str(v)), q, pace=False, loop=True, clock=lambda: 50.0
        )
        for i, (v, q) in enumerate(zip(videos, queues, strict=True))
    ]
    pairer = FramePairer(queues, tolerance=0.025)
    for c in caps:
        c.start()
    sets = []
    try:
        while len(sets) < 70:  # three and a half passes of 20 frames
            s = pairer.next(timeout=5.0)
            assert s is not None, "a looping camera stopped delivering"
            sets.append(s)
    finally:
        for c in caps:
            c.stop()
        for c in caps:
            c.join(10)
    assert pairer.unpaired == 0
    assert [(a.index, b.index) for a, b in sets] == [(i % 20, i % 20) for i in range(70)]
    assert np.allclose([a.t for a, _ in sets], 50.0 + np.arange(70) / 20.0)
    assert all(a.t == b.t for a, b in sets)


def test_looping_file_that_holds_no_video_is_an_error_not_a_spin(tmp_path: Path) -> None:
    junk = tmp_path / "notes.mp4"
    junk.write_text("this is not a video\n" * 100)
    q = FrameQueue(4)
    cap = CameraCapture(0, "hall", OpenCVSource(str(junk)), q, pace=False, loop=True)
    _drain(cap, q)
    st = cap.status()
    assert st["state"] == ERROR and st["loops"] == 0


def test_loop_is_refused_on_a_live_source() -> None:
    with pytest.raises(ValueError, match="loop is for video files only"):
        CameraCapture(
            0, "door", OpenCVSource("rtsp://127.0.0.1:8554/cam"), FrameQueue(2), loop=True
        )


def test_truncated_file_ends_with_a_warning_and_counts_what_is_missing(
    walk_video: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    data = walk_video.read_bytes()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(data[: len(data) // 2])  # a copy that stopped halfway
    q = FrameQueue(64)
    cap = CameraCapture(0, "hall", OpenCVSource(str(cut)), q, pace=False)
    with caplog.at_level(logging.INFO, logger="gaitwatch.daemon.capture"):
        frames = _drain(cap, q)
    st = cap.status()
    assert st["state"] == ENDED and len(frames) == st["frames"] == 22
    assert st["truncated"] == 40 - 22  # the header announces 40 frames
    assert "truncated" in st["error"] and "after frame 21" in st["error"]
    (warning,) = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert "truncated" in warning.getMessage() and "re-copy the file" in warning.getMessage()
    # the whole file ends cleanly: nothing truncated, nothing said
    q2 = FrameQueue(64)
    whole = CameraCapture(0, "hall", OpenCVSource(str(walk_video)), q2, pace=False)
    _drain(whole, q2)
    assert whole.status()["truncated"] == 0 and whole.status()["error"] is None


def test_corrupt_and_dropped_frames_are_warned_once_not_per_frame(
    walk_video: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    data = bytearray(walk_video.read_bytes())
    starts = [i for i in range(len(data) - 1) if data[i] == 0xFF and data[i + 1] == 0xD8]
    for k in (5, 20, 30):
        data[starts[k] : starts[k] + 700] = bytes(700)
    bad = tmp_path / "corrupt.avi"
    bad.write_bytes(bytes(data))
    q = FrameQueue(3)
    cap = CameraCapture(0, "hall", OpenCVSource(str(bad)), q, pace=True)  # nobody reads
    with caplog.at_level(logging.WARNING, logger="gaitwatch.daemon.capture"):
        cap.start()
        cap.join(20)
    st = cap.status()
    assert st["corrupt"] == 3 and st["dropped"] == 37 - 3
    said = [r.getMessage() for r in caplog.records]
    assert len([m for m in said if "corrupt frame(s)" in m]) == 1
    assert len([m for m in said if "dropped so far" in m]) == 1
    assert "1 frame(s) dropped so far" in next(m for m in said if "dropped so far" in m)


def test_a_missing_file_is_logged_as_an_error_with_what_to_check(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    q = FrameQueue(4)
    cap = CameraCapture(0, "hall", OpenCVSource(str(tmp_path / "nope.mp4")), q)
    with caplog.at_level(logging.INFO, logger="gaitwatch.daemon.capture"):
        _drain(cap, q)
    (record,) = [r for r in caplog.records if "nope.mp4" in r.getMessage()]
    assert record.levelno == logging.ERROR
    assert "check the path" in record.getMessage() and "[[cameras]] source" in record.getMessage()
