"""Camera intrinsics from many views of a ChArUco board, and the checks that refuse bad ones.

The person waves the printed board in front of the camera. From every
looked-at frame we keep only the detected corners (`View`); frames are not
kept. `select_views` picks a well-spread set: each view is summarised by where
the board is in the image, how large it is and how it is tilted (a rough pose
with a guessed focal length is enough for that), and views are taken by
farthest-point sampling in that space, so a hundred near-identical frames
count as one. `calibrate` then runs `cv2.calibrateCameraExtended`, drops
views that do not fit the others (motion blur, a wrong detection) and
recalibrates once.

The result is refused (`CalibrationRefused`, with advice) when there are too
few distinct views, when the corners never reach the image edges (distortion
is then unknown there), when the RMS reprojection error is above the
threshold, or when OpenCV's own standard deviation of the focal length says the
views did not pin it down (board never tilted).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from .board import BoardDetector

logger = logging.getLogger(__name__)


class CalibrationRefused(RuntimeError):
    """The data cannot give a trustworthy calibration; the message says what to do instead."""


@dataclass(frozen=True)
class View:
    """The board corners seen in one frame.

    Attributes
    ----------
    index : int
        Frame number in the source.
    ids : (N,) int ndarray
        Corner identifiers.
    corners : (N, 2) float64 ndarray
        Their image positions, pixels.
    """

    index: int
    ids: NDArray[np.int32]
    corners: NDArray[np.float64]


@dataclass(frozen=True)
class Settings:
    """Thresholds of view selection and of refusal (defaults suit 640-1920 px cameras)."""

    min_corner_fraction: float = 0.3  # a view must show this share of the board's corners
    min_views: int = 8
    max_views: int = 30
    min_separation: float = 0.08  # in descriptor units (image widths, 45 degrees of tilt)
    max_rms_px: float = 1.0
    max_focal_std: float = 0.005  # relative standard deviation of fx, fy
    min_coverage: float = 0.4  # share of a 6x6 image grid the selected corners touch
    k3: bool = False  # fit the third radial coefficient (wide-angle lenses)


@dataclass(frozen=True)
class Intrinsics:
    """A calibration result.

    Attributes
    ----------
    K : (3, 3) ndarray
        Intrinsic matrix.
    dist : (4,) or (5,) ndarray
        k1 k2 p1 p2 [k3].
    size : tuple[int, int]
        Image width and height.
    rms_px : float
        RMS reprojection error over all corners of the used views.
    view_errors_px : (V,) ndarray
        RMS error of each used view.
    used : list[int]
        Frame indices of the used views.
    rejected : list[int]
        Frame indices of selected views dropped as not fitting the others.
    std : (4,) ndarray
        Standard deviations of fx, fy, cx, cy reported by OpenCV.
    coverage : float
        Share of the image grid cells that corners fell in.
    """

    K: NDArray[np.float64]
    dist: NDArray[np.float64]
    size: tuple[int, int]
    rms_px: float
    view_errors_px: NDArray[np.float64]
    used: list[int]
    rejected: list[int] = field(default_factory=list)
    std: NDArray[np.float64] = field(default_factory=lambda: np.zeros(4))
    coverage: float = 0.0


def collect_views(
    frames: Iterable[tuple[int, NDArray[np.uint8]]],
    detector: BoardDetector,
    settings: Settings = Settings(),
    *,
    progress: Callable[[int, int, int], None] | None = None,
    stop_at_distinct: int | None = None,
) -> tuple[list[View], tuple[int, int] | None, int]:
    """Detect the board in frames; keep usable views only.

    Parameters
    ----------
    progress : callable, optional
        Called as ``progress(frames, views, distinct)`` after every tenth view
        (a live source shows the person how far along they are).
    stop_at_distinct : int, optional
        Stop reading once `select_views` finds this many distinct views (a
        live source need not run its whole time).

    Returns
    -------
    views : list[View]
        Frames with enough non-collinear corners.
    size : tuple[int, int] or None
        Frame width and height (None when there was no frame).
    n_frames : int
        Frames looked at.
    """
    need = max(6, int(np.ceil(settings.min_corner_fraction * detector.spec.n_corners)))
    views: list[View] = []
    size: tuple[int, int] | None = None
    n = 0
    for index, frame in frames:
        n += 1
        fsize = (frame.shape[1], frame.shape[0])
        if size is None:
            size = fsize
        elif fsize != size:
            raise ValueError(f"frame {index}: size {fsize} differs from the first frame's {size}")
        det = detector.detect(frame)
        if det is None or len(det.ids) < need or detector.collinear(det.ids):
            continue
        views.append(View(index, det.ids, det.corners))
        if len(views) % 10 == 0 and (progress is not None or stop_at_distinct is not None):
            distinct = len(select_views(views, detector, size, settings))
            if progress is not None:
                progress(n, len(views), distinct)
            if stop_at_distinct is not None and distinct >= stop_at_distinct:
                break
    return views, size, n


def view_descriptor(
    view: View, detector: BoardDetector, size: tuple[int, int]
) -> NDArray[np.float64]:
    """Where, how large and how tilted the board is in a view -> (5,) ndarray.

    ``[u/W, v/H, sqrt(area/image area), tilt_x/45deg, tilt_y/45deg]``; the tilt
    comes from a PnP pose with a guessed camera (f = W, centre in the middle),
    which is rough but ranks views correctly.
    """
    w, h = size
    K = np.array([[w, 0, (w - 1) / 2], [0, w, (h - 1) / 2], [0, 0, 1]], np.float64)
    obj = detector.object_points(view.ids)
    ok, rvec, _ = cv2.solvePnP(obj, view.corners, K, None, flags=cv2.SOLVEPNP_IPPE)
    normal = cv2.Rodrigues(rvec)[0][:, 2] if ok else np.array([0.0, 0.0, 1.0])
    if normal[2] < 0:
        normal = -normal
    tilt_x = np.degrees(np.arctan2(normal[1], normal[2]))
    tilt_y = np.degrees(np.arctan2(normal[0], normal[2]))
    hull = cv2.convexHull(view.corners.astype(np.float32))
    area = cv2.contourArea(hull)
    centre = view.corners.mean(axis=0)
    return np.array(
        [centre[0] / w, centre[1] / h, np.sqrt(area / (w * h)), tilt_x / 45.0, tilt_y / 45.0]
    )


def select_views(
    views: list[View],
    detector: BoardDetector,
    size: tuple[int, int],
    settings: Settings = Settings(),
) -> list[View]:
    """Well-spread, distinct views by farthest-point sampling of `view_descriptor`.

    The first pick is the view showing most corners; each next pick is the view
    farthest from all picked ones, until ``max_views`` or until the farthest is
    closer than ``min_separation`` (the rest are repeats).
    """
    if not views:
        return []
    D = np.stack([view_descriptor(v, detector, size) for v in views])
    n_corners = np.array([len(v.ids) for v in views])
    # Among equally distant candidates prefer the more complete view.
    bonus = 1e-3 * n_corners / n_corners.max()
    chosen = [int(np.argmax(n_corners))]
    dmin = np.linalg.norm(D - D[chosen[0]], axis=1)
    while len(chosen) < settings.max_views:
        score = dmin + bonus
        score[chosen] = -np.inf
        nxt = int(np.argmax(score))
        if dmin[nxt] < settings.min_separation:
            break
        chosen.append(nxt)
        dmin = np.minimum(dmin, np.linalg.norm(D - D[nxt], axis=1))
    return [views[i] for i in sorted(chosen)]


def coverage(views: list[View], size: tuple[int, int], cells: int = 6) -> float:
    """Share of a ``cells`` x ``cells`` grid over the image that some corner falls in."""
    if not views:
        return 0.0
    pts = np.concatenate([v.corners for v in views])
    gx = np.clip((pts[:, 0] / size[0] * cells).astype(int), 0, cells - 1)
    gy = np.clip((pts[:, 1] / size[1] * cells).astype(int), 0, cells - 1)
    return len(set(zip(gx.tolist(), gy.tolist(), strict=True))) / cells**2


def _run_calibration(
    views: list[View], detector: BoardDetector, size: tuple[int, int], k3: bool
) -> tuple[
    float, NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]
]:
    obj = [detector.object_points(v.ids).astype(np.float32) for v in views]
    img = [v.corners.astype(np.float32).reshape(-1, 1, 2) for v in views]
    flags = 0 if k3 else cv2.CALIB_FIX_K3
    criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-10)
    rms, K, dist, _, _, std_in, _, per_view = cv2.calibrateCameraExtended(
        obj, img, size, np.eye(3), np.zeros(5), flags=flags, criteria=criteria
    )
    return (
        float(rms),
        np.asarray(K, np.float64),
        np.asarray(dist, np.float64).reshape(-1)[: 5 if k3 else 4],
        np.asarray(std_in, np.float64).reshape(-1)[:4],
        np.asarray(per_view, np.float64).ravel(),
    )


def calibrate(
    views: list[View],
    detector: BoardDetector,
    size: tuple[int, int],
    settings: Settings = Settings(),
) -> Intrinsics:
    """Calibrate from all collected views (selection, calibration, outlier pass, checks).

    Raises
    ------
    CalibrationRefused
        With advice, when the views or the fit are not good enough.
    """
    n_seen = len(views)
    selected = select_views(views, detector, size, settings)
    if len(selected) < settings.min_views:
        raise CalibrationRefused(
            f"too few distinct views of the board: {len(selected)} (from {n_seen} frames with "
            f"the board), need {settings.min_views}. Move the board slowly through the whole "
            f"image (centre, edges, corners), near and far, and tilt it about 30-45 degrees "
            f"left, right, up and down; hold each position for a second."
        )
    cov = coverage(selected, size)
    rms, K, dist, std, per_view = _run_calibration(selected, detector, size, settings.k3)
    rejected: list[int] = []
    bad = per_view > max(2.5 * float(np.median(per_view)), 0.5 * settings.max_rms_px)
    if bad.any() and len(selected) - int(bad.sum()) >= settings.min_views:
        rejected = [v.index for v, b in zip(selected, bad, strict=True) if b]
        logger.info("dropping %d views that do not fit: frames %s", len(rejected), rejected)
        selected = [v for v, b in zip(selected, bad, strict=True) if not b]
        rms, K, dist, std, per_view = _run_calibration(selected, detector, size, settings.k3)
    result = Intrinsics(
        K, dist, size, rms, per_view, [v.index for v in selected], rejected, std, cov
    )
    check_intrinsics(result, settings)
    return result


def check_intrinsics(result: Intrinsics, settings: Settings = Settings()) -> None:
    """Refuse a calibration that would mislead (see the module docstring)."""
    if result.rms_px > settings.max_rms_px:
        raise CalibrationRefused(
            f"reprojection error {result.rms_px:.2f} px is above {settings.max_rms_px:g} px. "
            f"Check that the board options match the printed board (measure a square), that "
            f"the board is flat (tape it to a stiff card), and move it slowly to avoid motion "
            f"blur; good light helps."
        )
    if result.coverage < settings.min_coverage:
        raise CalibrationRefused(
            f"the board covered only {100 * result.coverage:.0f} % of the image "
            f"(need {100 * settings.min_coverage:.0f} %): lens distortion near the edges would "
            f"be a guess. Bring the board into every corner and along every edge of the image."
        )
    f = result.K[0, 0], result.K[1, 1]
    rel = max(result.std[0] / f[0], result.std[1] / f[1])
    if rel > settings.max_focal_std:
        raise CalibrationRefused(
            f"the views do not pin down the focal length (uncertainty {100 * rel:.1f} %, "
            f"limit {100 * settings.max_focal_std:.1f} %): the board was seen too nearly "
            f"face-on. Tilt it about 30-45 degrees in several directions."
        )
    cx, cy = result.K[0, 2], result.K[1, 2]
    w, h = result.size
    if not (0.2 * w < cx < 0.8 * w and 0.2 * h < cy < 0.8 * h):
        raise CalibrationRefused(
            f"the principal point ({cx:.0f}, {cy:.0f}) is far from the image centre: the views "
            f"are too similar. Show the board in more positions and tilts."
        )
