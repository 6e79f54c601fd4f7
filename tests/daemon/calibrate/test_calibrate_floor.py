"""The floor world frame from a board lying on the floor, seen by two cameras."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from charuco_scene import DIST_TRUE, FLOOR_BOARD, FLOOR_CAMERAS, K_TRUE, floor_frames, look_at

from gaitwatch.daemon.calibrate.board import BoardDetector, Detection
from gaitwatch.daemon.calibrate.floor import (
    CalibrationRefused,
    average_detections,
    board_to_world,
    collect_detections,
    floor_pose,
    world_pose,
)


def rotation_error_deg(rvec: np.ndarray, R_true: np.ndarray) -> float:
    R = cv2.Rodrigues(rvec)[0]
    return float(np.degrees(np.arccos(np.clip((np.trace(R.T @ R_true) - 1) / 2, -1, 1))))


@pytest.mark.parametrize("which", [0, 1])
def test_floor_pose_within_a_degree_and_two_centimetres(which: int) -> None:
    det = BoardDetector(FLOOR_BOARD)
    dets, size, n = collect_detections(enumerate(floor_frames(which)), det)
    assert size == (960, 720) and len(dets) == n == 6
    pose = floor_pose(dets, det, K_TRUE, DIST_TRUE)
    R_true, t_true = look_at(*FLOOR_CAMERAS[which])
    assert rotation_error_deg(pose.rvec, R_true) < 1.0
    centre_err = np.linalg.norm(pose.centre - FLOOR_CAMERAS[which][0])
    assert centre_err < 0.02, f"camera centre off by {100 * centre_err:.1f} cm"
    assert np.linalg.norm(pose.tvec - t_true) < 0.02
    assert pose.n_corners == FLOOR_BOARD.n_corners and pose.rms_px < 0.5


def test_board_lies_in_the_positive_quadrant_of_the_floor() -> None:
    det = BoardDetector(FLOOR_BOARD)
    obj = det.object_points(np.arange(FLOOR_BOARD.n_corners, dtype=np.int32))
    A, b = board_to_world(FLOOR_BOARD)
    world = (obj - b) @ A  # A is its own inverse and symmetric
    w, h = FLOOR_BOARD.size_m
    assert np.allclose(world[:, 2], 0.0)
    assert world[:, 0].min() > 0 and world[:, 0].max() < w
    assert world[:, 1].min() > 0 and world[:, 1].max() < h
    assert np.isclose(np.linalg.det(A), 1.0)
    # corner 0 (top-left of the print) is one square in from the left, one down from the top
    sq = FLOOR_BOARD.square_m
    assert world[0] == pytest.approx([sq, h - sq, 0.0])
    # a pose of the board maps world points where the board pose maps board points
    rvec_b, tvec_b = np.array([0.3, -0.2, 0.1]), np.array([0.1, 0.2, 3.0])
    rvec_w, tvec_w = world_pose(FLOOR_BOARD, rvec_b, tvec_b)
    via_board = cv2.Rodrigues(rvec_b)[0] @ obj.T + tvec_b[:, None]
    via_world = cv2.Rodrigues(rvec_w)[0] @ world.T + tvec_w[:, None]
    assert np.allclose(via_board, via_world)


def test_no_board_or_moving_board_is_refused() -> None:
    det = BoardDetector(FLOOR_BOARD)
    with pytest.raises(CalibrationRefused, match="not found in any frame"):
        floor_pose([], det, K_TRUE, DIST_TRUE)
    d0 = det.detect(floor_frames(0)[0])
    assert d0 is not None
    moved = [Detection(d0.ids, d0.corners + k * 3.0) for k in range(4)]
    with pytest.raises(CalibrationRefused, match="moved by"):
        floor_pose(moved, det, K_TRUE, DIST_TRUE)
    few = [Detection(d0.ids[:5], d0.corners[:5])]
    with pytest.raises(CalibrationRefused, match="are only 5 .need 6"):
        floor_pose(few, det, K_TRUE, DIST_TRUE)


def test_average_keeps_steady_corners() -> None:
    ids = np.array([0, 1, 2], np.int32)
    a = Detection(ids, np.array([[0.0, 0.0], [10.0, 0.0], [20.0, 0.0]]))
    b = Detection(ids[:2], np.array([[0.2, 0.0], [10.2, 0.0]]))
    c = Detection(ids[:2], np.array([[0.4, 0.0], [10.4, 0.0]]))
    avg, spread = average_detections([a, b, c])
    assert avg.ids.tolist() == [0, 1]  # corner 2 seen in 1 of 3 frames
    assert avg.corners[:, 0] == pytest.approx([0.2, 10.2])
    assert spread == pytest.approx(0.2)
