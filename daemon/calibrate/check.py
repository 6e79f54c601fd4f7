"""Sanity numbers of a calibration, and a person's height measured through it.

A wrong calibration file gives weeks of wrong gait numbers without any error,
so `check` prints what a person can verify with a tape measure: the camera's
height above the floor, its tilt, its field of view, and the height of
someone walking through the view, measured from the silhouette:

1. the lowest silhouette point is the foot on the floor: its pixel ray meets
   z = 0 at the foot position P (`Camera.floor_point`);
2. the highest silhouette point is the top of the head: its pixel ray passes
   over the vertical line through P, and the height of the point of that line
   closest to the ray is the person's height.

The median over frames is robust against a foot in the air or a hand above
the head. A height several centimetres off the person's real height means the
intrinsics or the floor pose are wrong.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.floor_level import (
    MIN_LEVEL_FRAMES,
    frame_row_offset,
    near_foot_m,
    rows_to_tilt_deg,
)
from gaitwatch.tracker.silhouette import SegmentationParams, SilhouetteExtractor

logger = logging.getLogger(__name__)

MIN_SILHOUETTE_PX = 400  # smaller blobs are noise or too far away to measure


@dataclass(frozen=True)
class CameraSummary:
    """What a person can check about one camera.

    Attributes
    ----------
    height_m : float
        Height of the optical centre above the floor.
    tilt_deg : float
        Angle of the optical axis below the horizontal (positive: looking down).
    roll_deg : float
        Angle of the image rows against the horizontal.
    hfov_deg, vfov_deg : float
        Horizontal and vertical field of view through the image edge midpoints
        (distortion included).
    axis_floor_m : float or None
        Horizontal distance from the camera to where the optical axis meets the
        floor; None when it does not (camera looking up or level).
    extrinsics_missing : bool
        Rotation and translation are the zero placeholders `intrinsics` writes.
    """

    height_m: float
    tilt_deg: float
    roll_deg: float
    hfov_deg: float
    vfov_deg: float
    axis_floor_m: float | None
    extrinsics_missing: bool


def _angle(a: NDArray[np.float64], b: NDArray[np.float64]) -> float:
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b), -1.0, 1.0))))


def summarize(cam: Camera) -> CameraSummary:
    """Height, tilt, roll and field of view of a calibrated camera."""
    axis = cam.R[2]  # optical axis in world coordinates (row of R = column of R')
    xaxis = cam.R[0]
    w, h = cam.size
    cx, cy = cam.K[0, 2], cam.K[1, 2]
    edges = np.array([[-0.5, cy], [w - 0.5, cy], [cx, -0.5], [cx, h - 0.5]])
    _, rays = cam.pixel_ray(edges)
    centre = cam.center
    axis_floor = None
    if axis[2] < -1e-6:
        hit = centre + (-centre[2] / axis[2]) * axis
        axis_floor = float(np.hypot(*(hit[:2] - centre[:2])))
    missing = not np.any(cam.rvec) and not np.any(cam.tvec)
    return CameraSummary(
        height_m=float(centre[2]),
        tilt_deg=float(np.degrees(np.arcsin(np.clip(-axis[2], -1, 1)))),
        roll_deg=float(np.degrees(np.arcsin(np.clip(xaxis[2], -1, 1)))),
        hfov_deg=_angle(rays[0], rays[1]),
        vfov_deg=_angle(rays[2], rays[3]),
        axis_floor_m=axis_floor,
        extrinsics_missing=missing,
    )


def summary_warnings(s: CameraSummary) -> list[str]:
    """Plain-language doubts about a summary (empty when it looks like a home camera)."""
    if s.extrinsics_missing:
        return ["no floor calibration yet: run `gaitwatch calibrate floor` for this camera"]
    out = []
    if not 0.3 <= s.height_m <= 4.0:
        out.append(
            f"camera height {s.height_m:.2f} m is implausible for a room: "
            f"check the floor calibration and the board options (square size)"
        )
    if s.tilt_deg < -10:
        out.append(f"camera looks {-s.tilt_deg:.0f} degrees up: the floor pose is probably wrong")
    if abs(s.roll_deg) > 20:
        out.append(f"camera is rolled {s.roll_deg:.0f} degrees: is it mounted sideways?")
    return out


def silhouette_extremes(
    mask: NDArray[np.bool_ | np.uint8], rows: int = 3
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    """Foot and head-top pixels of the largest blob of a foreground mask.

    Parameters
    ----------
    mask : (H, W) ndarray
        Foreground (non-zero) pixels.
    rows : int
        Rows at each end averaged for the x position.

    Returns
    -------
    (foot_uv, head_uv) : two (2,) ndarrays, or None
        The bottom edge and the top edge of the blob (pixel edges, so half a
        pixel beyond the outermost pixel centres). None when the blob is small
        or touches the top or bottom image border (the person is cut off).
    """
    m = (np.asarray(mask) > 0).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    if n < 2:
        return None
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[k, cv2.CC_STAT_AREA] < MIN_SILHOUETTE_PX:
        return None
    top = int(stats[k, cv2.CC_STAT_TOP])
    bottom = top + int(stats[k, cv2.CC_STAT_HEIGHT]) - 1
    if top <= 0 or bottom >= m.shape[0] - 1:
        return None
    ys, xs = np.nonzero(labels == k)
    head_x = xs[ys < top + rows].mean()
    foot_x = xs[ys > bottom - rows].mean()
    return np.array([foot_x, bottom + 0.5]), np.array([head_x, top - 0.5])


def height_at(cam: Camera, foot_uv: NDArray[np.float64], head_uv: NDArray[np.float64]) -> float:
    """Height of the head-top ray above the foot's floor point (NaN when undefined).

    With foot point P on the floor, head ray C + u d and the vertical line
    P + s e_z, the closest point of the line to the ray is at
    ``s = (w_z - d_z (d . w)) / (1 - d_z^2)`` with ``w = C - P``.
    """
    P = cam.floor_point(np.asarray(foot_uv, np.float64))
    if not np.all(np.isfinite(P)):
        return float("nan")
    C, d = cam.pixel_ray(np.asarray(head_uv, np.float64))
    w = C - P
    denom = 1.0 - d[2] ** 2
    if denom < 1e-9:
        return float("nan")
    return float((w[2] - d[2] * np.dot(d, w)) / denom)


@dataclass(frozen=True)
class HeightMeasurement:
    """A person's height from a walk.

    Attributes
    ----------
    median_m : float or None
        Median over measured frames; None when no frame could be measured.
    q25_m, q75_m : float or None
        Quartiles, which show how steady the measurement is.
    n_frames : int
        Frames with a measurable silhouette.
    """

    median_m: float | None
    q25_m: float | None
    q75_m: float | None
    n_frames: int


def person_masks(
    frames: Iterable[tuple[int, NDArray[np.uint8]]], work_width: int = 640
) -> Iterable[tuple[int, NDArray[np.bool_]]]:
    """Person masks from the project's background subtraction (`gaitwatch.tracker.silhouette`).

    The extractor learns the empty room from the first frames, so a video
    should start before the person enters. ``work_width`` is higher than the
    tracker's default because a height is read from the silhouette's ends:
    at 640 px a 2 m tall view is about 3 mm per pixel.
    """
    ext = SilhouetteExtractor(SegmentationParams(work_width=work_width))
    for index, frame in frames:
        yield index, ext.apply(frame)


class FloorLine:
    """Where a walker of known height meets the floor, against the calibration's floor.

    Watches the masks going to `measure_height` and keeps, per frame, only
    `floor_level.frame_row_offset` (a number): the rows between the
    silhouette's lowest row and the floor line at the depth the walker's
    apparent height gives. A median well off zero is a tilt error of the
    floor pose, which the height measurement alone can mistake for a height.
    """

    def __init__(self, cam: Camera, height_m: float | None, skip: int = 10) -> None:
        self.cam = cam
        self.height_m = height_m
        self.near_foot_m = near_foot_m(height_m) if height_m else 0.0  # as the tracker's
        self.skip = skip  # as `measure_height`: the background model is still learning
        self.offsets: list[float] = []

    def watch(
        self, masks: Iterable[tuple[int, NDArray[np.bool_]]]
    ) -> Iterable[tuple[int, NDArray[np.bool_]]]:
        """The same masks, their row offsets noted on the way."""
        for n, (index, mask) in enumerate(masks):
            if self.height_m is not None and n >= self.skip:
                off = frame_row_offset(
                    np.asarray(mask, dtype=bool), self.cam, self.height_m, self.near_foot_m,
                    MIN_SILHOUETTE_PX,
                )  # fmt: skip
                if off is not None:
                    self.offsets.append(off)
            yield index, mask

    def result(self) -> tuple[float, float, int] | None:
        """Median rows (> 0: the feet lower than the calibration's floor), the tilt that is
        in degrees, and the frames counted; None below `floor_level.MIN_LEVEL_FRAMES`."""
        if len(self.offsets) < MIN_LEVEL_FRAMES:
            return None
        rows = float(np.median(self.offsets))
        return rows, rows_to_tilt_deg(self.cam, rows), len(self.offsets)


def measure_height(
    cam: Camera,
    masks: Iterable[tuple[int, NDArray[np.bool_ | np.uint8]]],
    *,
    skip: int = 10,
    plausible: tuple[float, float] = (0.5, 2.5),
    progress: Callable[[int], None] | None = None,
) -> HeightMeasurement:
    """Median height of the person in foreground masks seen through ``cam``.

    The first ``skip`` masks are ignored (the background model is still
    learning); per-frame heights outside ``plausible`` (two people, a door
    opening) are dropped.
    """
    heights = []
    for n, (_, mask) in enumerate(masks):
        if progress is not None:
            progress(n)
        if n < skip:
            continue
        ends = silhouette_extremes(mask)
        if ends is None:
            continue
        hgt = height_at(cam, *ends)
        if np.isfinite(hgt) and plausible[0] <= hgt <= plausible[1]:
            heights.append(hgt)
    if not heights:
        return HeightMeasurement(None, None, None, 0)
    q25, med, q75 = np.percentile(heights, [25, 50, 75])
    return HeightMeasurement(float(med), float(q25), float(q75), len(heights))
