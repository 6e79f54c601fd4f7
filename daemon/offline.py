"""Offline analysis of recorded videos: segment, track (IPF) and measure, for `gaitwatch analyze`.

Frames are decoded one at a time from every camera's video and dropped as
soon as their silhouette is taken: nothing but points and numbers outlives a
frame, and nothing of a frame is written anywhere.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker import Bout, Tracker, TrackerConfig, TrackResult
from gaitwatch.tracker.camera import CalibrationError, Camera
from gaitwatch.tracker.floor_level import MAX_LEVEL_DEG, TILT_WARN_DEG, Levelling
from gaitwatch.tracker.joints import JOINTS
from gaitwatch.tracker.packed_mask import pack_mask, unpack_mask
from gaitwatch.tracker.silhouette import SilhouetteExtractor, estimate_background, quality_runs
from gaitwatch.tracker.view_check import VIEWS_APART_M, ViewAgreement

logger = logging.getLogger(__name__)

MIN_HEIGHT_M, MAX_HEIGHT_M = 0.5, 2.5
# The clip's own background: the median of this many frames sampled evenly over the whole
# clip, each held at most this wide (the extractor segments at 320 px), only in memory.
BACKGROUND_SAMPLES, BACKGROUND_WIDTH = 50, 640
POOR_SILHOUETTE_FRAC = 0.1  # warn when more of the frames with a person than this are poor


class AnalyzeError(Exception):
    """Bad input to the offline analysis; the message says what and how to fix it."""


def load_calibration_file(path: Path) -> list[Camera]:
    """Cameras of a calibration file, TOML or Qualisys ``.qca.txt`` (told apart by content,
    `calibrate.formats`), with errors naming the file, table and key."""
    from gaitwatch.daemon.calibrate.formats import read_calibration

    try:
        return read_calibration(Path(path))
    except CalibrationError as exc:
        raise AnalyzeError(str(exc)) from None


def check_height(height_m: float) -> float:
    """The person's height, refused outside 0.5-2.5 m."""
    if not (MIN_HEIGHT_M <= height_m <= MAX_HEIGHT_M):
        raise AnalyzeError(
            f"--height {height_m:g}: expected the person's height in metres, "
            f"between {MIN_HEIGHT_M} and {MAX_HEIGHT_M}"
        )
    return float(height_m)


#: A video at most this many pixels narrower or shorter than its calibration is that camera's
#: image cropped at its right or bottom edge by the encoder (H.264 codes 1920x1088 and may
#: store 1920x1080: the balance clips' cam01 and cam02 against their Qualisys calibration).
ENCODER_CROP_PX = 16


def fit_cameras_to_videos(videos: Sequence[Path], cameras: list[Camera]) -> list[Camera]:
    """The cameras, each at its video's size where the video is the calibrated image cropped
    at the right or bottom edge by at most `ENCODER_CROP_PX` (the intrinsics are kept: a crop
    there moves no pixel); any other mismatch is left for `open_videos` to refuse."""
    if len(videos) != len(cameras):
        return cameras
    out = []
    for path, cam in zip(videos, cameras, strict=True):
        cap = cv2.VideoCapture(str(path))
        w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        cap.release()
        dw, dh = cam.size[0] - w, cam.size[1] - h
        if (dw, dh) != (0, 0) and 0 <= dw <= ENCODER_CROP_PX and 0 <= dh <= ENCODER_CROP_PX:
            logger.warning(
                "video %s is %dx%d and calibration table [%s] says %dx%d: read as the "
                "calibrated image cropped by %d px at its right and %d px at its bottom edge "
                "(an encoder's padding), with the calibration's intrinsics",
                path, w, h, cam.table, cam.size[0], cam.size[1], dw, dh,
            )  # fmt: skip
            cam = dataclasses.replace(cam, size=(w, h))
        out.append(cam)
    return out


def open_videos(
    videos: Sequence[Path], cameras: list[Camera]
) -> tuple[list[cv2.VideoCapture], float, int]:
    """Open every video; returns the captures, the frame rate and the frame count (shortest)."""
    if len(videos) != len(cameras):
        raise AnalyzeError(
            f"{len(videos)} video(s) given but the calibration has {len(cameras)} camera(s) "
            f"({', '.join(c.table for c in cameras)}): give one video per camera, in calibration "
            "order"
        )
    caps, rates, counts = [], [], []
    for path, cam in zip(videos, cameras, strict=True):
        if not Path(path).is_file():
            raise AnalyzeError(f"video {path}: no such file")
        cap = cv2.VideoCapture(str(path))
        if not cap.isOpened():
            raise AnalyzeError(
                f"video {path}: OpenCV cannot open it (not a video, or an unknown codec)"
            )
        w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        if (w, h) != tuple(cam.size):
            raise AnalyzeError(
                f"video {path} is {w}x{h} but calibration table [{cam.table}] says "
                f"{cam.size[0]}x{cam.size[1]}: calibrate at the video's resolution"
            )
        caps.append(cap)
        rates.append(cap.get(cv2.CAP_PROP_FPS) or 0.0)
        counts.append(int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0))
    return caps, float(rates[0]), min(counts)


def load_background(path: Path, camera: Camera) -> NDArray[np.uint8]:
    """A background image for one camera, checked against its size."""
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise AnalyzeError(f"background {path}: cannot read it as an image")
    if img.shape[1::-1] != tuple(camera.size):
        raise AnalyzeError(
            f"background {path} is {img.shape[1]}x{img.shape[0]}, camera [{camera.table}] is "
            f"{camera.size[0]}x{camera.size[1]}"
        )
    return img


def log_levelling(levelling: Levelling, what: str) -> None:
    """Say what the floor levelling measured: info when applied, a warning when the
    calibration's tilt looks off by more than `floor_level.TILT_WARN_DEG`."""
    if levelling.offset_rows is None or levelling.tilt_deg is None:
        return
    rows, tilt = levelling.offset_rows, levelling.tilt_deg
    if not levelling.applied:
        logger.warning(
            "%s: the feet meet the floor %+.1f rows (%+.1f degrees of tilt) off the "
            "calibration's floor, more than %.0f degrees: not levelled. Check the calibration "
            "with `gaitwatch calibrate check VIDEO --expect-height H`",
            what, rows, tilt, MAX_LEVEL_DEG,
        )  # fmt: skip
    elif abs(tilt) > TILT_WARN_DEG:
        logger.warning(
            "%s: camera rows levelled by %+.1f to the floor (%+.2f degrees of tilt: re-run "
            "`gaitwatch calibrate floor`)", what, rows, tilt,
        )  # fmt: skip
    else:
        logger.info("%s: camera rows levelled by %+.1f to the floor", what, rows)


def log_view_agreement(check: ViewAgreement, what: str, hint: str) -> None:
    """Warn when the cameras put the person's feet `view_check.VIEWS_APART_M` or more apart."""
    apart = check.median_apart_m()
    if apart is None or apart <= VIEWS_APART_M:
        return
    tables = ", ".join(f"[{cam.table}]" for cam in check.cameras)
    logger.warning(
        "%s: the cameras %s put the person's feet %.2f m apart (median of %d frames; in "
        "agreement they are 0.2-0.3 m apart): %s Or one camera does not see the feet.",
        what, tables, apart, len(check.apart), hint,
    )  # fmt: skip


def clip_backgrounds(
    videos: Sequence[Path],
    cameras: list[Camera],
    n_frames: int,
    timings: dict[str, float] | None = None,
) -> list[NDArray[np.uint8] | None]:
    """Each camera's background estimated from its own clip (`estimate_background`).

    A first pass over the videos: frames are decoded and dropped, and only
    `BACKGROUND_SAMPLES` of them, sampled evenly over the whole clip and scaled
    to at most `BACKGROUND_WIDTH`, are held in memory for the median; nothing
    is written. Returns full-size images, one per camera; None for a camera
    whose first frame shows nobody against that estimate (its background
    model then learns the empty scene from the first frames, as before).
    ``timings``, when given, gets the seconds of the three parts: decoding the
    clip (``background.decode_s``), the medians (``background.estimate_s``) and
    the first frame's probe (``background.probe_s``).
    """
    clock = time.perf_counter()
    caps, _, _ = open_videos(videos, cameras)
    wanted = set(np.linspace(0, max(n_frames - 1, 0), BACKGROUND_SAMPLES).round().astype(int))
    samples: list[list[NDArray[np.uint8]]] = [[] for _ in caps]
    sizes: list[tuple[int, int]] = [tuple(cam.size) for cam in cameras]  # type: ignore[misc]
    try:
        for index in range(n_frames):
            for k, cap in enumerate(caps):
                if index not in wanted:
                    cap.grab()
                    continue
                ok, frame = cap.read()
                if not ok or frame is None:
                    continue
                w, h = frame.shape[1], frame.shape[0]
                scale = min(1.0, BACKGROUND_WIDTH / float(w))
                small = cv2.resize(frame, (round(w * scale), round(h * scale)), cv2.INTER_AREA)
                samples[k].append(np.asarray(small, np.uint8))
                del frame
    finally:
        for cap in caps:
            cap.release()
    spent = {"decode_s": time.perf_counter() - clock, "estimate_s": 0.0, "probe_s": 0.0}
    images = []
    for cam, size, frames in zip(cameras, sizes, samples, strict=True):
        if len(frames) < 3:
            raise AnalyzeError(
                f"camera [{cam.table}]: only {len(frames)} frame(s) could be read to estimate "
                "the background; give --background IMAGE of the empty scene"
            )
        clock = time.perf_counter()
        bg = estimate_background(frames)
        spent["estimate_s"] += time.perf_counter() - clock
        clock = time.perf_counter()
        probe = SilhouetteExtractor(background=bg)
        probe.apply(frames[0])
        spent["probe_s"] += time.perf_counter() - clock
        if probe.last is None:
            # the first frame shows the empty scene: the background model learns it there,
            # as with a person who walks into an empty room
            images.append(None)
            logger.info("camera [%s]: the first frame shows the empty scene", cam.table)
            continue
        images.append(np.asarray(cv2.resize(bg, size, interpolation=cv2.INTER_LINEAR), np.uint8))
        logger.info(
            "camera [%s]: someone is in view from the first frame and no --background was "
            "given, so the background was estimated from %d frames of the clip (temporal "
            "median, people left out)", cam.table, len(frames),
        )  # fmt: skip
    if timings is not None:
        timings.update({f"background.{k}": v for k, v in spent.items()})
    return images


def log_silhouette_quality(quality: dict[int, list[str]], cameras: list[Camera]) -> None:
    """Warn, per camera, when many frames' silhouettes are fragmented, cut or too small,
    naming the frames and what to do; a poor silhouette is never tracked silently."""
    hints = {
        "fragmented": "clothes close to the background's colour, or a background that changed: "
        "give --background IMAGE of the empty scene, or light the room evenly",
        "cut": "the body leaves the image: place the camera so the whole body, feet "
        "included, is in view",
        "too_small": "the person is too small or too faint: move the camera closer, or give "
        "--background IMAGE of the empty scene",
    }
    for k, cam in enumerate(cameras):
        flags = {i: q[k] for i, q in quality.items() if k < len(q)}
        present = [i for i, f in flags.items() if f != "none"]
        if not present:
            continue
        for flag, hint in hints.items():
            runs = quality_runs(flags, flag)
            count = sum(b - a + 1 for a, b in runs)
            if count <= POOR_SILHOUETTE_FRAC * len(present):
                continue
            where = ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in runs[:8])
            more = f" and {len(runs) - 8} more runs" if len(runs) > 8 else ""
            logger.warning(
                "camera [%s]: the silhouette is %s on %d of the %d frames with a person "
                "(%.0f %%; frames %s%s): %s", cam.table, flag.replace("_", " "), count,
                len(present), 100.0 * count / len(present), where, more, hint,
            )  # fmt: skip


def segmented_frames(
    videos: Sequence[Path],
    cameras: list[Camera],
    extractors: list[SilhouetteExtractor],
    counts: dict[str, int],
    quality: dict[int, list[str]] | None = None,
) -> Iterator[list[NDArray[np.bool_]] | None]:
    """Each frame's silhouettes, one per camera, decoded and segmented one frame at a time.

    None for a frame OpenCV could not segment (counted in ``counts["corrupt"]``);
    ``counts["read"]`` is the frames read; ``quality[index]``, when given, gets
    each camera's `SilhouetteExtractor.quality`. The pixels go no further than here.
    """
    caps, _, _ = open_videos(videos, cameras)
    counts.update(read=0, corrupt=0)
    try:
        while True:
            frames = []
            for cap in caps:
                ok, frame = cap.read()
                frames.append(frame if ok else None)
            if any(f is None for f in frames):
                return
            index = counts["read"]
            counts["read"] += 1
            try:
                masks = [ext.apply(f) for ext, f in zip(extractors, frames, strict=True)]
                if quality is not None:
                    quality[index] = [ext.quality for ext in extractors]
            except cv2.error:
                counts["corrupt"] += 1
                logger.warning("frame %d: could not be segmented; skipped", index)
                masks = None
            del frames
            yield masks
    finally:
        for cap in caps:
            cap.release()


class SegmentOnce:
    """The tracker's frame source (`Tracker.track` reads it twice) segmenting each frame once.

    The first pass over the frames (the lone camera's levelling) keeps the masks it
    read, bit-packed in memory; the second replays them, dropping each as it goes,
    and then reads on from the same segmentation, whose background model has seen
    exactly those frames: the masks a second, fresh segmentation would give, for
    half the decoding and segmenting (`gaitwatch bench`'s segmentation was a
    quarter of the episode's time). Levelling stops after ``floor_level_frames``
    frames with a person, so what is held is bounded the same way. A third call
    segments afresh.
    """

    def __init__(self, segment: Callable[[], Iterator[list[NDArray[np.bool_]] | None]]) -> None:
        self._segment = segment
        self._calls = 0
        self._source: Iterator[list[NDArray[np.bool_]] | None] | None = None
        # per frame read by the first pass: each view's packed bits (None: empty) and size
        self._held: deque[tuple[tuple[NDArray[np.uint8] | None, tuple[int, int]], ...] | None]
        self._held = deque()

    def __call__(self) -> Iterator[list[NDArray[np.bool_]] | None]:
        self._calls += 1
        if self._calls == 1:
            self._source = self._segment()
            return self._record(self._source)
        if self._calls == 2 and self._source is not None:
            return self._replay(self._source)
        return self._segment()

    def _record(
        self, source: Iterator[list[NDArray[np.bool_]] | None]
    ) -> Iterator[list[NDArray[np.bool_]] | None]:
        for masks in source:
            if masks is None:
                self._held.append(None)
            else:
                # an empty view (nobody in the room yet) is held as its size alone
                held = tuple((pack_mask(m) if m.any() else None, m.shape) for m in masks)
                self._held.append(held)  # type: ignore[arg-type]
            yield masks

    def _replay(
        self, source: Iterator[list[NDArray[np.bool_]] | None]
    ) -> Iterator[list[NDArray[np.bool_]] | None]:
        while self._held:
            item = self._held.popleft()
            if item is None:
                yield None
                continue
            yield [
                np.zeros((h, w), bool) if bits is None else unpack_mask(bits, h, w)
                for bits, (h, w) in item
            ]
        yield from source


def analyze_videos(
    videos: Sequence[Path],
    cameras: list[Camera],
    height_m: float,
    *,
    fps: float | None = None,
    backgrounds: Sequence[Path] | None = None,
    tracker_config: TrackerConfig | None = None,
    rng: np.random.Generator | None = None,
    progress: Callable[[int, int], None] | None = None,
    level_progress: Callable[[int, int], None] | None = None,
    timings: dict[str, float] | None = None,
    keep: Callable[[TrackResult], None] | None = None,
) -> dict[str, Any]:
    """Segment, track and measure synchronised videos; returns the spec's analyze JSON object.

    A lone camera is levelled first (`floor_level.level_cameras`): a pass
    that only segments, over at most ``floor_level_frames`` frames with a
    person, measures the rows by which its calibration misses the floor;
    ``level_progress(done, total)`` follows it as ``progress`` follows the
    tracking. ``timings``, when given, receives the seconds spent decoding and
    segmenting (``segment_s``, both passes) and tracking (``track_s``), and
    the number of likelihood evaluations (``likelihoods``), for the benchmark;
    also the seconds of the parts outside both: opening the videos
    (``open_s``), the clip's background (``background_s``, with its parts from
    `clip_backgrounds`) and building the result (``result_s``, the gait included).
    ``keep``, when given, is called with the tracker's result before the JSON is built: the
    harness keeps it to score gait changes again without tracking again
    (`scripts/evaluate.py --keep-tracking`).
    """
    clock = time.perf_counter()
    height_m = check_height(height_m)
    cameras = fit_cameras_to_videos(videos, cameras)
    caps, video_fps, n_frames = open_videos(videos, cameras)
    for cap in caps:
        cap.release()
    rate = float(fps) if fps else video_fps
    if not rate or rate <= 0:
        raise AnalyzeError("the video does not state its frame rate: give it with --fps")
    if backgrounds and len(backgrounds) != len(cameras):
        raise AnalyzeError(f"{len(backgrounds)} --background image(s) for {len(cameras)} camera(s)")
    # a person in view from the first frame leaves no empty-room frame to learn from:
    # without --background, the clip's own median is the background
    spent: dict[str, float] = {"open_s": time.perf_counter() - clock}
    clock = time.perf_counter()
    images: list[NDArray[np.uint8] | None] = (
        [load_background(bg, cam) for bg, cam in zip(backgrounds, cameras, strict=True)]
        if backgrounds
        else clip_backgrounds(videos, cameras, n_frames, spent)
    )
    spent["background_s"] = time.perf_counter() - clock

    def extractors() -> list[SilhouetteExtractor]:
        return [SilhouetteExtractor(background=img) for img in images]

    counts: dict[str, int] = {}
    quality: dict[int, list[str]] = {}  # the last pass's flags per frame win
    frames = SegmentOnce(lambda: segmented_frames(videos, cameras, extractors(), counts, quality))

    def report(name: str, done: int) -> None:
        follow = level_progress if name == "levelling" else progress
        if follow is not None:
            follow(done, n_frames)

    result = Tracker(tracker_config).track(
        frames, cameras, height_m, rate, rng=rng, progress=report
    )
    if keep is not None:
        keep(result)
    log_levelling(result.levelling, f"camera [{cameras[0].table}]")
    log_silhouette_quality(quality, cameras)
    order = ", ".join(f"[{cam.table}]" for cam in cameras)
    log_view_agreement(
        result.view_check, "analyze", f"are the videos given in the calibration's order ({order})?"
    )
    if timings is not None:
        segment_s = result.seconds["frames.levelling"] + result.seconds["frames.tracking"]
        track_s = result.seconds["floor_level"] + result.seconds["tracking"]
        timings.update(segment_s=segment_s, track_s=track_s, likelihoods=float(result.likelihoods))
        timings.update({k: v for k, v in result.seconds.items() if k.startswith("stage.")})
        timings.update(spent)
    if counts["read"] == 0:
        raise AnalyzeError(f"video {videos[0]}: no frame could be decoded")
    if not result.tracked:
        raise AnalyzeError(
            f"no person found in {', '.join(str(v) for v in videos)}: nobody moved in front of a "
            "learnt background (give --background IMAGE if the person is there from the first "
            "frame)"
        )
    clock = time.perf_counter()
    out = build_result(
        result, cameras, height_m, frames_read=counts["read"], corrupt=counts["corrupt"]
    )
    if timings is not None:
        timings["result_s"] = time.perf_counter() - clock
    return out


def build_result(
    result: TrackResult,
    cameras: list[Camera],
    height_m: float,
    *,
    frames_read: int,
    corrupt: int = 0,
) -> dict[str, Any]:
    """The analyze JSON: frames with points and DOFs, the levelling applied, and one gait
    object per walking bout."""
    fps = result.fps
    frames = [
        {
            "index": i,
            "t": round(i / fps, 6),
            "weight": round(est.overlap, 4),
            "points": {n: [round(float(v), 5) for v in est.points[n]] for n in JOINTS},
            "dof": [round(float(v), 4) for v in est.dof],
        }
        for i, est in enumerate(result.estimates)
        if est is not None
    ]
    episodes = [bout_json(b) for b in result.bouts()]
    lev = result.levelling
    return {
        "version": 1,
        "fps": fps,
        "cameras": [c.name for c in cameras],
        "height_m": height_m,
        "joints": list(JOINTS),
        "frames_read": frames_read,
        "corrupt_frames": corrupt,
        "floor_level": {
            "offset_rows": None if lev.offset_rows is None else round(lev.offset_rows, 2),
            "tilt_deg": None if lev.tilt_deg is None else round(lev.tilt_deg, 3),
            "applied": lev.applied,
        },
        "frames": frames,
        "episodes": episodes,
    }


def bout_json(bout: Bout) -> dict[str, Any]:
    """One walking bout of the analyze JSON: its frames, whether its gait could be measured
    and why not, its parameters and why each null one is null."""
    verdict = bout.gait.verdict
    measurable = bool(verdict.get("measurable", True))
    return {
        "start_frame": bout.first,
        "end_frame": bout.last,
        "status": "measured" if measurable else "unmeasurable",
        "reason": None if measurable else verdict.get("detail"),
        "gait": bout.gait.parameters,
        "null_reasons": dict(bout.gait.null_reasons),
    }


def result_trajectories(result: dict[str, Any]) -> tuple[dict[str, NDArray[np.float64]], list[int]]:
    """Points (T, 3) per joint of the tracked frames of a result, and their frame indices."""
    idx = [f["index"] for f in result["frames"]]
    pts = {
        n: np.array([f["points"][n] for f in result["frames"]], dtype=np.float64).reshape(-1, 3)
        for n in result["joints"]
    }
    return pts, idx
