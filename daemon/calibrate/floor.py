"""The world frame from a ChArUco board lying flat on the floor.

World frame of the spec: metres, right-handed, z up, floor z = 0. The board
gives it: the origin is the outer corner of the printed pattern that is at
the *bottom left* of the print (the last row, first column), x runs along the
bottom edge to the right (the board's rows), y along the left edge towards
the top of the print, z up out of the floor. The board then covers
``0 <= x <= width, 0 <= y <= height`` of the world.

In OpenCV's board frame (origin top left, x right, y down the page, z into the
page) a world point X is ``X_board = A @ X + b`` with ``A = diag(1, -1, -1)``
(a half turn about x, so it stays a rotation) and ``b = (0, height, 0)``. With
the board pose ``X_cam = R_b @ X_board + t_b`` from `cv2.solvePnP`, the
camera's world -> camera transform is ``R = R_b @ A``, ``t = R_b @ b + t_b``.

A static camera sees the same board in many frames; the corner positions are
median-averaged over frames before one PnP, which cuts the image noise.
Every camera that sees the same board placement gets the same world frame.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from .board import BoardDetector, BoardSpec, Detection
from .intrinsics import CalibrationRefused

logger = logging.getLogger(__name__)

A_WORLD_TO_BOARD = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class FloorPose:
    """The camera's pose in the floor world frame.

    Attributes
    ----------
    rvec, tvec : (3,) ndarray
        World -> camera Rodrigues rotation and translation (spec section 2).
    rms_px : float
        RMS reprojection error of the averaged corners.
    n_frames : int
        Frames in which the board was found.
    n_corners : int
        Corners used in the PnP.
    spread_px : float
        Median over corners of their frame-to-frame scatter (movement shows here).
    """

    rvec: NDArray[np.float64]
    tvec: NDArray[np.float64]
    rms_px: float
    n_frames: int
    n_corners: int
    spread_px: float

    @property
    def centre(self) -> NDArray[np.float64]:
        """Camera centre in world coordinates, C = -R' t."""
        R = cv2.Rodrigues(self.rvec)[0]
        return -R.T @ self.tvec


def board_to_world(spec: BoardSpec) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(A, b)`` with ``X_board = A @ X_world + b`` (see the module docstring)."""
    return A_WORLD_TO_BOARD.copy(), np.array([0.0, spec.size_m[1], 0.0])


def world_pose(
    spec: BoardSpec, rvec_board: NDArray[np.float64], tvec_board: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World -> camera (rvec, tvec) from the board -> camera pose."""
    A, b = board_to_world(spec)
    R_b = cv2.Rodrigues(np.asarray(rvec_board, np.float64))[0]
    R = R_b @ A  # X_cam = R_b (A X + b) + t_b
    t = R_b @ b + np.asarray(tvec_board, np.float64).reshape(3)
    return np.asarray(cv2.Rodrigues(R)[0], np.float64).reshape(3), t


def average_detections(
    detections: list[Detection], min_share: float = 0.5
) -> tuple[Detection, float]:
    """Median corner positions over frames of a static scene.

    Corners seen in fewer than ``min_share`` of the frames are dropped (a
    corner found only now and then is the least reliable).

    Returns
    -------
    Detection
        One averaged detection.
    spread : float
        Median over corners of the median absolute deviation of their positions, pixels.
    """
    by_id: dict[int, list[NDArray[np.float64]]] = {}
    for det in detections:
        for i, c in zip(det.ids.tolist(), det.corners, strict=True):
            by_id.setdefault(i, []).append(c)
    need = max(1, int(np.ceil(min_share * len(detections))))
    ids = sorted(i for i, cs in by_id.items() if len(cs) >= need)
    corners = np.array([np.median(np.array(by_id[i]), axis=0) for i in ids]).reshape(-1, 2)
    spreads = [
        float(np.median(np.linalg.norm(np.array(by_id[i]) - corners[k], axis=1)))
        for k, i in enumerate(ids)
    ]
    return Detection(np.array(ids, np.int32), corners), float(np.median(spreads)) if ids else 0.0


def collect_detections(
    frames: Iterable[tuple[int, NDArray[np.uint8]]],
    detector: BoardDetector,
    max_detections: int = 30,
) -> tuple[list[Detection], tuple[int, int] | None, int]:
    """Board detections in up to ``max_detections`` frames; also the frame size and count."""
    dets: list[Detection] = []
    size: tuple[int, int] | None = None
    n = 0
    for _, frame in frames:
        n += 1
        size = (frame.shape[1], frame.shape[0])
        det = detector.detect(frame)
        if det is not None:
            dets.append(det)
            if len(dets) >= max_detections:
                break
    return dets, size, n


def floor_pose(
    detections: list[Detection],
    detector: BoardDetector,
    K: NDArray[np.float64],
    dist: NDArray[np.float64],
    *,
    max_rms_px: float = 2.0,
    max_spread_px: float = 1.5,
) -> FloorPose:
    """The world pose of the camera from board detections on the floor.

    Raises
    ------
    CalibrationRefused
        No or too few corners, board or camera moving, or a pose that does not fit.
    """
    if not detections:
        raise CalibrationRefused(
            "the board was not found in any frame. Lay it flat on the floor, fully in view "
            "and well lit, check the board options match the printed board, and for a distant "
            "floor print it larger (squares of 80 mm or more)."
        )
    det, spread = average_detections(detections)
    if len(det.ids) < 6 or detector.collinear(det.ids):
        what = "in one line" if len(det.ids) >= 6 else f"only {len(det.ids)}"
        raise CalibrationRefused(
            f"the board corners found reliably are {what} (need 6 or more, not in one line): "
            f"bring the board closer to the camera or print it larger (squares of 80 mm or "
            f"more for a camera 3 m away at 960 px)."
        )
    if spread > max_spread_px:
        raise CalibrationRefused(
            f"the board corners moved by {spread:.1f} px between frames: keep the camera and "
            f"the board still while the floor is calibrated."
        )
    obj = detector.object_points(det.ids)
    n, rvecs, tvecs, errs = cv2.solvePnPGeneric(obj, det.corners, K, dist, flags=cv2.SOLVEPNP_IPPE)
    if n == 0:
        raise CalibrationRefused(
            "OpenCV found no board pose; check the intrinsics and board options"
        )
    best = int(np.argmin(np.asarray(errs).ravel()))
    rvec, tvec = cv2.solvePnPRefineLM(obj, det.corners, K, dist, rvecs[best], tvecs[best])
    proj, _ = cv2.projectPoints(obj, rvec, tvec, K, dist)
    rms = float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - det.corners) ** 2, axis=1))))
    if rms > max_rms_px:
        raise CalibrationRefused(
            f"the board pose does not fit its corners (reprojection error {rms:.2f} px, limit "
            f"{max_rms_px:g} px): the intrinsics may belong to another camera or resolution, "
            f"or the board is not flat."
        )
    R_b = cv2.Rodrigues(rvec)[0]
    if R_b[2, 2] < 0:
        # The board's z axis points into the floor; seen from above it points away from
        # the camera. Otherwise the pose is a mirrored solution.
        raise CalibrationRefused("the board pose came out seen from below the floor; retry")
    rvec_w, tvec_w = world_pose(
        detector.spec, np.asarray(rvec, np.float64).ravel(), np.asarray(tvec, np.float64).ravel()
    )
    pose = FloorPose(rvec_w, tvec_w, rms, len(detections), len(det.ids), spread)
    if pose.centre[2] <= 0:
        raise CalibrationRefused("the camera came out below the floor; check the board options")
    return pose
