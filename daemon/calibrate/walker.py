"""`gaitwatch calibrate walker`: a camera's floor pose (and focal length) from a person walking.

The video is decoded twice with OpenCV, in memory only: a first pass samples
frames for the background, a second segments every frame and keeps, per
frame, only the silhouette's head-top and foot pixels for
`gaitwatch.tracker.walker_calibration`. The background is the image given
with ``--background``, or else the per-pixel median of frames sampled over
the whole clip, so a walker who is in view from the first frame is found too
(the median shows the empty scene wherever the person does not stand still
for half the clip).

Recommended use (what `analyze` without a calibration calls)::

    cameras, report = calibrate_from_video(Path("walk.mp4"), 1.72)
    print(report.text)
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from numpy.typing import NDArray

from gaitwatch.daemon.calibrate.frames import FrameSource, SourceError
from gaitwatch.daemon.calibrate.intrinsics import CalibrationRefused
from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.silhouette import (
    SegmentationParams,
    SilhouetteExtractor,
    estimate_background,
)
from gaitwatch.tracker.walker_calibration import WalkerCalibration, calibrate_walker
from gaitwatch.tracker.walker_cut import calibrate_cut_walker

logger = logging.getLogger(__name__)

#: Frames sampled over the clip for its median background.
BACKGROUND_SAMPLES = 31
#: Segmentation width of frames at least twice as wide (`calibration_extractor`); it was 640, in
#: image mode, which on 640x480 rendered walks left the camera 6.8 cm off (rms, 24 walks of the
#: tuning seeds 0, 10, 20, focal given) against 2.5 cm for MOG2 at 320.
WORK_WIDTH = 320


class WalkerRefused(CalibrationRefused):
    """The walk cannot calibrate the camera; the message says why and what to do."""


@dataclass(frozen=True)
class WalkerReport:
    """What `calibrate_from_video` found and how.

    Attributes
    ----------
    result : WalkerCalibration
    frames_read : int
        Frames decoded and segmented.
    background : str
        Where the background came from ("the clip's median of 31 frames", an image).
    text : str
        The result in words, as the command prints it.
    """

    result: WalkerCalibration
    frames_read: int
    background: str
    text: str


def clip_samples(video: Path, samples: int = BACKGROUND_SAMPLES) -> list[NDArray[np.uint8]]:
    """``samples`` frames spread over the whole clip, held in memory only."""
    with FrameSource(str(video)) as src:
        count = src.info.frame_count
        step = max(1, count // samples) if count > 0 else 1
        picked = [frame for _, frame in src.frames(step=step, max_frames=samples)]
    if len(picked) < 3:
        raise SourceError(f"{video}: only {len(picked)} frame(s) could be read")
    return picked


def clip_background(video: Path, samples: int = BACKGROUND_SAMPLES) -> NDArray[np.uint8]:
    """The empty scene from ``samples`` frames spread over the whole clip, held in memory only
    (`silhouette.estimate_background`, as `analyze` estimates it)."""
    return estimate_background(clip_samples(video, samples))


def frame_samples(
    frames: Sequence[NDArray[np.uint8]], samples: int = BACKGROUND_SAMPLES
) -> list[NDArray[np.uint8]]:
    """`clip_samples` of frames already in memory (every ``len // samples``-th frame, at most
    ``samples``), for the evaluation on rendered walks."""
    step = max(1, len(frames) // samples)
    return list(frames[::step][:samples])


def empty_views(
    samples: Sequence[NDArray[np.uint8]], background: NDArray[np.uint8], threshold: float = 30.0
) -> list[NDArray[np.uint8]]:
    """The samples with whoever passes painted over by the background: where a pixel is farther
    than ``threshold`` (BGR distance) from it, grown by about 1/150 of the width. The rest keeps
    the camera's own noise, which the segmentation's background model learns from them."""
    bg = np.asarray(background)
    grow = max(3, 2 * (bg.shape[1] // 320) + 1)
    kernel = np.ones((grow, grow), np.uint8)
    out = []
    for frame in samples:
        far = np.linalg.norm(frame.astype(np.float32) - bg.astype(np.float32), axis=2) > threshold
        far = cv2.dilate(far.astype(np.uint8), kernel) > 0
        out.append(np.where(far[..., None], bg, frame).astype(np.uint8))
    return out


def calibration_extractor(
    background: NDArray[np.uint8], samples: Sequence[NDArray[np.uint8]] = ()
) -> SilhouetteExtractor:
    """The segmentation a walker calibration reads its silhouettes from.

    Frames at least twice `WORK_WIDTH` wide: the learning (MOG2) extractor at `WORK_WIDTH`,
    first shown the background and then the clip's ``samples`` with the walker painted over
    (`empty_views`), so it starts from the empty scene with the camera's noise learnt and
    freezes its learning around the walker from the first frame. Narrower frames: the image
    mode (a fixed difference against ``background``, with its blur and shadow rules), at their
    own width.

    Why: on 640x480 rendered walks the image mode's blur and shadow rules moved the
    silhouette's ends by a few pixels, enough to tilt the fitted camera by 1-2 degrees (focal
    given, held-out seeds 40 and 50, `scripts/eval_walker_calibration.py`: 3 of 8 square-on
    views within 3 cm / 1 degree, worst 11.6 cm; this way 8 of 8, worst 2.7 cm). MOG2 needs
    the noise averaged by the scaling down: at a frame's own width it read three 320x240
    side walks' cameras 10-20 cm high where the image mode read 5-11 cm; and shown the
    noise-free median alone (no samples) its spread stays at MOG2's initial one and the noise
    joins the silhouette (+12.7 and +15.4 cm on two held-out walks). docs/tracker-decisions.md.
    """
    bg = np.asarray(background)
    if bg.shape[1] < 2 * WORK_WIDTH:
        # no shadow cap (a head kept through the shadow test): this path was measured without
        # it, and with it the 320x240 side walk of tests/daemon/calibrate read 6.1 cm high
        params = SegmentationParams(work_width=bg.shape[1], shadow_cap=0.0)
        return SilhouetteExtractor(params, background=bg)
    ext = SilhouetteExtractor(SegmentationParams(work_width=WORK_WIDTH))
    for frame in [bg, *empty_views(samples, bg)]:
        ext.apply(frame)
    return ext


def _masks(
    video: Path,
    background: NDArray[np.uint8],
    samples: Sequence[NDArray[np.uint8]],
    progress: Callable[[int], None] | None,
    counter: list[int],
) -> Iterator[NDArray[np.bool_]]:
    ext = calibration_extractor(background, samples)
    with FrameSource(str(video)) as src:
        for n, (_, frame) in enumerate(src.frames()):
            counter[0] = n + 1
            if progress is not None:
                progress(n)
            yield ext.apply(frame)


def _video_fps(video: Path) -> float:
    """The clip's frame rate (20 where the file does not say), for the tracker's frames."""
    with FrameSource(str(video)) as src:
        fps = float(src.info.fps or 0.0)
    return fps if np.isfinite(fps) and fps > 0 else 20.0


def describe(res: WalkerCalibration) -> str:
    """The result in words: camera 1.21 m above the floor, tilted 3.4 degrees down, ..."""
    s = res.sigma
    if res.focal_source == "assumed":
        rel = 100 * s["focal_px"] / res.focal_px
        focal = f"focal {res.focal_px:.0f} px (assumed, +-{rel:.0f} %)"
    elif res.focal_given:
        focal = f"focal {res.focal_px:.0f} px (given)"
    else:
        focal = f"focal {res.focal_px:.0f} px (+-{100 * s['focal_px'] / res.focal_px:.1f} %)"
    way = "down" if res.pitch_deg >= 0 else "up"
    how = (
        res.detail
        if res.method == "body model"
        else f"from {res.frames_used} frames, the walk {res.walk_angle_deg:.0f} degrees from "
        f"the image plane, head tops fitted to {res.residual_px:.1f} px (median)"
    )
    return (
        f"camera {res.height_m:.2f} m above the floor (+-{100 * s['height_m']:.1f} cm), "
        f"tilted {abs(res.pitch_deg):.1f} degrees {way} (+-{s['pitch_deg']:.1f}), "
        f"roll {res.roll_deg + 0.0:.1f} degrees (+-{s['roll_deg']:.1f}), {focal}; {how}"
    )


def calibrate_from_video(
    video_path: Path | str,
    height_m: float,
    focal_px: float | None = None,
    hfov_deg: float | None = None,
    *,
    background: NDArray[np.uint8] | None = None,
    name: str | None = None,
    progress: Callable[[int], None] | None = None,
    dist: Sequence[float] | None = None,
) -> tuple[list[Camera], WalkerReport]:
    """Calibrate the camera of one video from the person walking through it (``dist``: the
    lens's OpenCV distortion when known, e.g. from `calibrate intrinsics`; none by default).

    Returns the one camera (world: floor z = 0, z up, x along the walk) and
    the report. Raises `WalkerRefused` when the walk cannot calibrate,
    `SourceError` for a video OpenCV cannot read, ValueError for bad numbers.
    """
    video = Path(video_path)
    if not video.is_file():
        raise SourceError(f"{video}: no such video file")
    picked = clip_samples(video)
    if background is None:
        bg = estimate_background(picked)
        where = f"the clip's median of {BACKGROUND_SAMPLES} frames"
    else:
        bg = background
        where = "the background image given"
    size = (int(bg.shape[1]), int(bg.shape[0]))
    counter = [0]
    res = calibrate_walker(
        _masks(video, bg, picked, progress, counter),
        size,
        height_m,
        focal_px=focal_px,
        hfov_deg=hfov_deg,
        dist=dist,
        name=name or video.stem,
    )
    if res.feet_cut:
        # no floor point: the verticals from the walker, the height from the body model
        res = calibrate_cut_walker(
            lambda: _masks(video, bg, picked, None, [0]), size, height_m, fps=_video_fps(video),
            focal_px=focal_px, hfov_deg=hfov_deg, dist=dist, name=name or video.stem,
        )  # fmt: skip
    if res.refusal is not None or res.camera is None:
        raise WalkerRefused(f"{video}: {res.refusal}")
    text = describe(res)
    logger.info("%s: %s", video, text)
    return [res.camera], WalkerReport(res, counter[0], where, text)


#: OpenCV's distortion coefficients in the spec's order (section 2: k1 k2 p1 p2, then k3).
DISTORTION_NAMES = ("k1", "k2", "p1", "p2", "k3")


def parse_distortions(text: str | Sequence[str]) -> tuple[float, ...]:
    """A known lens distortion as ``--distortions`` takes it: ``K1 [K2 [P1 P2 [K3]]]``,
    separate words or comma-separated, OpenCV's order as in the calibration TOML's
    ``distortions`` (the numbers `gaitwatch calibrate intrinsics` writes); padded with zeros
    to four. ValueError naming what is wrong: a word that is no number, more than five, one
    not finite, or a k1 of 1 or more in size (no lens bends that far)."""
    words = [text] if isinstance(text, str) else list(text)
    parts = [t.strip() for w in words for t in str(w).split(",")]
    if not parts or len(parts) > len(DISTORTION_NAMES) or any(not t for t in parts):
        raise ValueError(
            f"--distortions {' '.join(words)!r}: give 1 to 5 numbers, k1 [k2 [p1 p2 [k3]]] in "
            "OpenCV's order (the calibration TOML's distortions), e.g. --distortions -0.12 0.03"
        )
    values = []
    for name, t in zip(DISTORTION_NAMES, parts, strict=False):
        try:
            v = float(t)
        except ValueError:
            raise ValueError(f"--distortions: {name} {t!r} is not a number") from None
        # k1 sets the bend at the image's edge (-0.5..0.5 on ordinary lenses); k2 and k3 only
        # shape it and can be large in a wide lens's fit
        if not np.isfinite(v) or (name == "k1" and abs(v) >= 1.0):
            raise ValueError(
                f"--distortions: {name} = {t} is not a lens's distortion (k1 is within -1..1, "
                "typically -0.5..0.5): copy the distortions of the camera's calibration TOML "
                "(gaitwatch calibrate intrinsics)"
            )
        values.append(v)
    return tuple(values + [0.0] * (4 - len(values)))


def read_background(path: Path) -> NDArray[np.uint8]:
    """A background image file (the empty scene, same camera and resolution)."""
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise SourceError(f"{path}: cannot read this image (missing, or not PNG/JPEG)")
    return np.asarray(img, np.uint8)


def metadata(report: WalkerReport, height_m: float) -> dict[str, float | int | str | bool]:
    """The [metadata] table written beside the camera: how it was found and how sure."""
    meta = result_metadata(report.result, height_m, "gaitwatch calibrate walker")
    meta["background"] = report.background
    return meta


def result_metadata(
    r: WalkerCalibration, height_m: float, calibrated_by: str
) -> dict[str, float | int | str | bool]:
    """A walker calibration's numbers and their sigmas, as the [metadata] table holds them
    (`calibrate walker`, `analyze` without --calib and the daemon's walker calibration)."""
    meta: dict[str, float | int | str | bool] = {
        "calibrated_by": calibrated_by,
        "walker_height_m": float(height_m),
        "camera_height_m": round(r.height_m, 4),
        "camera_height_sigma_m": round(r.sigma["height_m"], 4),
        "tilt_deg": round(r.pitch_deg, 3),
        "tilt_sigma_deg": round(r.sigma["pitch_deg"], 3),
        "roll_deg": round(r.roll_deg, 3),
        "roll_sigma_deg": round(r.sigma["roll_deg"], 3),
        "focal_px": round(r.focal_px, 2),
        "focal_sigma_px": round(r.sigma["focal_px"], 2),
        "focal_given": bool(r.focal_given),
        "frames_used": int(r.frames_used),
        "method": r.method,
        "focal_source": r.focal_source,
    }
    if np.isfinite(r.residual_px):  # the body model's fit (the feet cut) has no head residual
        meta["residual_px"] = round(r.residual_px, 2)
    return meta
