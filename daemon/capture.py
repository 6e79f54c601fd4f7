"""Camera capture: one thread per camera, timestamped frames, pairing across cameras.

A camera is an OpenCV source (device index or path, video file, rtsp:// or
http:// URL) read by its own `CameraCapture` thread (``cv2`` releases the GIL
while decoding, so threads run in parallel). Frames go into a small bounded
`FrameQueue`. Queue policy:

- live sources and paced files: when the queue is full the OLDEST frame is
  dropped (and counted), so capture never waits for the pipeline;
- files with ``pace = false`` (replay as fast as possible): the reader waits
  for room instead, so a replay is complete and deterministic.

A file with ``loop = true`` is reopened at its end and played again, for soak
tests and demos; its media time goes on from where the previous pass ended, so
frame times keep increasing across passes and episodes and pairing stay right.

Frames never leave the process: they are kept in memory only, segmented and
forgotten.

What goes wrong is said and counted (``/health``'s camera entries): frames dropped
because the pipeline lagged (``dropped``), frames that did not decode or had the wrong
size (``corrupt``), frames a file's header announced that could not be read at its end
(``truncated``: the camera still ends, with the reason in ``error``), each logged at
WARNING when first seen and then at most every `WARN_EVERY_S`; a source that cannot be
opened is logged at ERROR (a file) or WARNING (a live camera, retried) with what to check.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np
from numpy.typing import NDArray

logger = logging.getLogger(__name__)

WARN_EVERY_S = 60.0  # repeated warnings of a count that keeps growing: at most this often

# Camera states, as /health reports them (spec section 6), plus "starting".
STARTING, RUNNING, RECONNECTING, ENDED, ERROR = (
    "starting",
    "running",
    "reconnecting",
    "ended",
    "error",
)


@dataclass(frozen=True)
class Frame:
    """One decoded frame of one camera."""

    camera: int  # index of the camera in config order
    index: int  # frame number since the source was (re)opened (or a loop restarted), 0-based
    t: float  # seconds (epoch); media time for files, arrival time for live sources
    image: NDArray[np.uint8] = field(repr=False)


def source_kind(source: str | int) -> str:
    """'device', 'stream' or 'file' for a configured source."""
    if isinstance(source, int) or (isinstance(source, str) and source.isdigit()):
        return "device"
    if "://" in source:
        return "stream"
    if source.startswith("/dev/"):
        return "device"
    return "file"


class VideoSource(Protocol):
    """What `CameraCapture` needs from a source; `OpenCVSource` is the real one."""

    live: bool

    def open(self) -> bool: ...
    def read(self) -> tuple[bool, NDArray[np.uint8] | None]: ...
    def fps(self) -> float | None: ...
    def remaining(self) -> bool: ...
    def frames_left(self) -> int: ...
    def release(self) -> None: ...


class OpenCVSource:
    """A ``cv2.VideoCapture`` on a device, a file or a URL."""

    def __init__(self, source: str | int) -> None:
        self.source = source
        self.kind = source_kind(source)
        self.live = self.kind != "file"
        self._cap: cv2.VideoCapture | None = None

    def open(self) -> bool:
        self.release()
        if self.kind == "file" and not Path(str(self.source)).is_file():
            return False
        src: str | int = int(self.source) if str(self.source).isdigit() else self.source
        cap = cv2.VideoCapture(src)
        if not cap.isOpened():
            cap.release()
            return False
        self._cap = cap
        return True

    def read(self) -> tuple[bool, NDArray[np.uint8] | None]:
        if self._cap is None:
            return False, None
        ok, frame = self._cap.read()
        return bool(ok), np.asarray(frame, np.uint8) if ok and frame is not None else None

    def fps(self) -> float | None:
        if self._cap is None:
            return None
        f = float(self._cap.get(cv2.CAP_PROP_FPS))
        return f if 0.5 < f < 1000 else None

    def remaining(self) -> bool:
        """For a file: whether frames are left after a failed read (a corrupt frame)."""
        return self.frames_left() > 0

    def frames_left(self) -> int:
        """For a file: how many frames its header announces past the read position (0 for a
        live source or when unknown)."""
        if self._cap is None or self.live:
            return 0
        pos = self._cap.get(cv2.CAP_PROP_POS_FRAMES)
        count = self._cap.get(cv2.CAP_PROP_FRAME_COUNT)
        return max(int(count - pos), 0) if count > 0 else 0

    def release(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None


class FrameQueue:
    """A bounded FIFO of frames; ``put`` drops the oldest or waits, per the caller."""

    def __init__(self, maxsize: int) -> None:
        if maxsize < 1:
            raise ValueError(f"queue size must be >= 1, got {maxsize}")
        self.maxsize = maxsize
        self._items: deque[Frame] = deque()
        self._cond = threading.Condition()
        self.dropped = 0

    def put(self, item: Frame, *, wait: bool = False, stop: threading.Event | None = None) -> None:
        with self._cond:
            if wait:
                while len(self._items) >= self.maxsize and not (stop and stop.is_set()):
                    self._cond.wait(0.1)
            if len(self._items) >= self.maxsize:
                self._items.popleft()
                self.dropped += 1
            self._items.append(item)
            self._cond.notify_all()

    def peek(self) -> Frame | None:
        with self._cond:
            return self._items[0] if self._items else None

    def get(self, timeout: float = 0.0) -> Frame | None:
        with self._cond:
            if not self._items and timeout > 0:
                self._cond.wait(timeout)
            if not self._items:
                return None
            item = self._items.popleft()
            self._cond.notify_all()
            return item

    def wait_for_item(self, timeout: float) -> bool:
        with self._cond:
            if not self._items:
                self._cond.wait(timeout)
            return bool(self._items)

    def __len__(self) -> int:
        with self._cond:
            return len(self._items)


@dataclass
class CaptureStats:
    """Counters of one camera, for /health and the logs."""

    frames: int = 0
    corrupt: int = 0
    truncated: int = 0  # frames a file announced that could not be read at its end
    reconnects: int = 0
    fps: float = 0.0
    last_error: str | None = None


class CameraCapture(threading.Thread):
    """Reads one camera into a `FrameQueue` until stopped, the file ends or the source fails.

    Parameters
    ----------
    index, name : the camera's place in config order and its name.
    source : a `VideoSource` (normally `OpenCVSource`).
    queue : where frames go.
    pace : files only: deliver at the file's frame rate (else as fast as possible).
    loop : files only: at the end, reopen the file and play it again; the media time
        of each pass follows the previous pass's last frame (one frame period later).
    fps : frame rate when the source reports none.
    expected_size : (width, height) of the calibration; frames of another size are corrupt.
    backoff : (first, max) seconds between reconnection attempts of a live source.
    clock : wall clock (seconds); injectable for tests.
    """

    MAX_CORRUPT_RUN = 25  # consecutive bad reads before a file is considered finished

    def __init__(
        self,
        index: int,
        name: str,
        source: VideoSource,
        queue: FrameQueue,
        *,
        pace: bool = True,
        loop: bool = False,
        fps: float | None = None,
        expected_size: tuple[int, int] | None = None,
        backoff: tuple[float, float] = (1.0, 30.0),
        clock: Callable[[], float] = time.time,
    ) -> None:
        super().__init__(name=f"capture-{name}", daemon=True)
        self.index = index
        self.camera_name = name
        self.source = source
        self.queue = queue
        self.pace = pace
        if loop and source.live:
            raise ValueError(f"camera {name}: loop is for video files only, not a live source")
        self.loop = loop
        self.loops = 0  # passes completed (and restarted) of a looping file
        self._next_t: float | None = None  # media time of the first frame of the next pass
        self.fps_hint = fps
        self.expected_size = expected_size
        self._size_given = expected_size
        self.backoff = backoff
        self.clock = clock
        self.stop_event = threading.Event()
        self.state = STARTING
        self.stats = CaptureStats()
        self._lock = threading.Lock()
        self._said: dict[str, tuple[int, float]] = {}  # count -> (value, when) last warned
        self._end_index = 0  # the frame after which a truncated file stopped decoding

    # -- public ------------------------------------------------------------------------------

    def stop(self) -> None:
        self.stop_event.set()

    def status(self) -> dict[str, Any]:
        """The camera's entry of /health."""
        with self._lock:
            return {
                "name": self.camera_name,
                "state": self.state,
                "fps": round(self.stats.fps, 2),
                "frames": self.stats.frames,
                "dropped": self.queue.dropped,
                "corrupt": self.stats.corrupt,
                "truncated": self.stats.truncated,
                "reconnects": self.stats.reconnects,
                "error": self.stats.last_error,
                **({"loops": self.loops} if self.loop else {}),
            }

    @property
    def finished(self) -> bool:
        """True once the thread will deliver no more frames (ended, error or stopped)."""
        return self.state in (ENDED, ERROR) or (self.ident is not None and not self.is_alive())

    # -- the thread --------------------------------------------------------------------------

    def _set(self, state: str, error: str | None = None) -> None:
        with self._lock:
            if state != self.state:
                # a camera that is down, or a file cut short, needs a person: not INFO
                level = logging.INFO
                if state == ERROR:
                    level = logging.ERROR
                elif state == RECONNECTING or (state == ENDED and error):
                    level = logging.WARNING
                logger.log(
                    level,
                    "camera %s: %s%s",
                    self.camera_name,
                    state,
                    f" ({error})" if error else "",
                )
            self.state = state
            if error is not None:
                self.stats.last_error = error

    def run(self) -> None:
        try:
            self._run()
        except Exception as exc:  # a bug must not kill the daemon silently
            logger.exception("camera %s: capture thread failed", self.camera_name)
            self._set(ERROR, f"internal error: {type(exc).__name__}")
        finally:
            self.source.release()

    def _run(self) -> None:
        delay = self.backoff[0]
        while not self.stop_event.is_set():
            if not self.source.open():
                if not self.source.live:
                    self._set(
                        ERROR,
                        "cannot open the file (missing, unreadable or not a video): check the "
                        f"path in this camera's [[cameras]] source = {self._where()}",
                    )
                    return
                self._set(
                    RECONNECTING,
                    "cannot open the source, retried with back-off: check that the camera is "
                    f"plugged in (or reachable) and this camera's source = {self._where()}",
                )
                if self.stop_event.wait(delay):
                    return
                delay = min(self.backoff[1], delay * 2)
                with self._lock:
                    self.stats.reconnects += 1
                continue
            outcome = self._read_until_failure()
            if outcome == "stopped":
                return
            if not self.source.live:
                if outcome == "ended" and self.loop:
                    with self._lock:
                        self.loops += 1
                    logger.debug("camera %s: end of file, pass %d", self.camera_name, self.loops)
                    continue  # reopened at the top; media time goes on from self._next_t
                if outcome == "ended":
                    self._set(ENDED, self._truncation())
                else:
                    self._set(ERROR, outcome)
                return
            # a live source dropped: reopen with back-off, starting from the first delay
            self._set(RECONNECTING, "the source stopped delivering frames")
            delay = self.backoff[0]
            if self.stop_event.wait(delay):
                return
            with self._lock:
                self.stats.reconnects += 1

    def _read_until_failure(self) -> str:
        """Deliver frames until a read fails; returns 'stopped', 'ended' or an error text."""
        fps = self.source.fps() or self.fps_hint or 20.0
        self.expected_size = self._size_given  # a reopened camera may come back at another size
        # a looping file's next pass starts one frame period after the last pass's last slot
        t0 = self._next_t if self._next_t is not None else self.clock()
        start_mono = time.monotonic()
        index = 0
        bad_run = 0  # failed reads since the last good frame
        invalid_run = 0  # decoded frames of the wrong shape in a row
        got_any = False
        last_t: float | None = None
        while not self.stop_event.is_set():
            ok, image = self.source.read()
            if not ok or image is None:
                more = not self.source.live and self.source.remaining()
                if more and bad_run < self.MAX_CORRUPT_RUN:
                    # counted as corrupt once a later frame decodes (else it was the end)
                    bad_run += 1
                    index += 1  # the undecodable frame still took its slot in the file's time
                    continue
                if not self.source.live:
                    self._next_t = t0 + index / fps  # where a looping file's next pass begins
                    left = self.source.frames_left()
                    if left > 0 and got_any:
                        # reads stopped with frames still announced: the file was cut short
                        with self._lock:
                            self.stats.truncated += left
                            self._end_index = index - bad_run - 1
                    return "ended" if got_any else "the file holds no decodable frame"
                return "read failed"
            if not self._valid(image):
                index += 1
                invalid_run += 1
                with self._lock:
                    self.stats.corrupt += 1
                if invalid_run >= self.MAX_CORRUPT_RUN and self.source.live:
                    return "frames keep arriving corrupt"
                continue
            invalid_run = 0
            if bad_run:
                with self._lock:
                    self.stats.corrupt += bad_run
                bad_run = 0
            if self.source.live:
                t = self.clock()
            else:
                t = t0 + index / fps  # media time: replay speed does not change measured speeds
                if self.pace:
                    ahead = start_mono + index / fps - time.monotonic()
                    if ahead > 0 and self.stop_event.wait(ahead):
                        return "stopped"
            if not got_any:
                self._set(RUNNING)
                got_any = True
            self.queue.put(
                Frame(self.index, index, t, image),
                wait=not self.source.live and not self.pace,
                stop=self.stop_event,
            )
            self._warn_growing(
                "dropped",
                self.queue.dropped,
                "frame(s) dropped so far: the pipeline lags behind this camera and keeps the "
                "newest frames; lower the camera's fps or resolution, or give the box more cores",
            )
            self._warn_growing(
                "corrupt",
                self.stats.corrupt,
                "corrupt frame(s) so far (undecodable, or not the stream's size): check the "
                "cable or the stream, or re-encode the file",
            )
            with self._lock:
                self.stats.frames += 1
                if last_t is not None and t > last_t:
                    inst = 1.0 / (t - last_t)
                    self.stats.fps = (
                        inst if self.stats.fps == 0 else 0.9 * self.stats.fps + 0.1 * inst
                    )
            last_t = t
            index += 1
        return "stopped"

    def _where(self) -> str:
        return repr(getattr(self.source, "source", "?"))

    def _truncation(self) -> str | None:
        """Why a file's end is not a clean end (None when it is)."""
        if not self.stats.truncated:
            return None
        return (
            f"truncated: the file stopped decoding after frame {self._end_index}, "
            f"{self.stats.truncated} frame(s) before the end its header announces; a walk "
            "there was cut short: check or re-copy the file"
        )

    def _warn_growing(self, what: str, value: int, text: str) -> None:
        """Warn when a count first moves, then at most every `WARN_EVERY_S` while it grows."""
        said, when = self._said.get(what, (0, -WARN_EVERY_S))
        now = time.monotonic()
        if value > said and now - when >= WARN_EVERY_S:
            self._said[what] = (value, now)
            logger.warning("camera %s: %d %s", self.camera_name, value, text)

    def _valid(self, image: NDArray[np.uint8]) -> bool:
        """A BGR uint8 frame of the stream's size (the first frame's, unless expected_size)."""
        if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3 or image.size == 0:
            return False
        size = (image.shape[1], image.shape[0])
        if self.expected_size is None:
            self.expected_size = size
        return size == tuple(self.expected_size)


class FramePairer:
    """Pairs the frames of several cameras by timestamp.

    A set is emitted when every camera's oldest frame lies within ``tolerance``
    seconds of the newest of them; older frames that cannot be paired are
    dropped (counted in ``unpaired``). With one camera every frame is a set.
    """

    def __init__(self, queues: list[FrameQueue], tolerance: float) -> None:
        self.queues = queues
        self.tolerance = tolerance
        self.unpaired = 0

    def next(self, timeout: float = 0.1) -> list[Frame] | None:
        """The next synchronised set (one frame per camera, camera order), or None for now."""
        deadline = time.monotonic() + timeout
        while True:
            heads = [q.peek() for q in self.queues]
            if all(h is not None for h in heads):
                newest = max(h.t for h in heads if h is not None)
                stale = [
                    i
                    for i, h in enumerate(heads)
                    if h is not None and h.t < newest - self.tolerance
                ]
                if not stale:
                    out = [q.get() for q in self.queues]
                    return [f for f in out if f is not None] if all(out) else None
                for i in stale:
                    self.queues[i].get()
                    self.unpaired += 1
                continue
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return None
            empty = next(i for i, h in enumerate(heads) if h is None)
            self.queues[empty].wait_for_item(min(remaining, 0.05))
