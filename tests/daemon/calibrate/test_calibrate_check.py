"""Camera summary (height, tilt, field of view) and a walker's height from silhouettes."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from charuco_scene import (
    DIST_TRUE,
    FLOOR_CAMERAS,
    K_TRUE,
    PERSON_HEIGHT,
    SIZE,
    look_at,
    person_mask,
    walking_frames,
)

from gaitwatch.daemon.calibrate import check
from gaitwatch.tracker.camera import Camera


def hall_camera(dist: np.ndarray = DIST_TRUE) -> Camera:
    R, t = look_at(*FLOOR_CAMERAS[0])
    return Camera("hall", SIZE, K_TRUE, dist, cv2.Rodrigues(R)[0].ravel(), t)


def test_summary_gives_height_tilt_and_field_of_view() -> None:
    cam = hall_camera(np.zeros(4))
    s = check.summarize(cam)
    C, target = FLOOR_CAMERAS[0]
    d = target - C
    assert s.height_m == pytest.approx(C[2])
    assert s.tilt_deg == pytest.approx(np.degrees(np.arctan2(-d[2], np.hypot(d[0], d[1]))))
    assert s.roll_deg == pytest.approx(0.0, abs=1e-9)
    f, cx, cy = K_TRUE[0, 0], K_TRUE[0, 2], K_TRUE[1, 2]
    hfov = np.degrees(np.arctan((cx + 0.5) / f) + np.arctan((SIZE[0] - 0.5 - cx) / f))
    vfov = np.degrees(np.arctan((cy + 0.5) / f) + np.arctan((SIZE[1] - 0.5 - cy) / f))
    assert s.hfov_deg == pytest.approx(hfov, abs=1e-6)
    assert s.vfov_deg == pytest.approx(vfov, abs=1e-6)
    assert s.axis_floor_m == pytest.approx(C[2] / np.tan(np.radians(s.tilt_deg)))
    assert check.summary_warnings(s) == []
    # barrel distortion widens the field of view
    assert check.summarize(hall_camera()).hfov_deg > hfov + 1.0


def test_summary_flags_missing_and_implausible_floor_pose() -> None:
    placeholder = Camera("x", SIZE, K_TRUE, DIST_TRUE, np.zeros(3), np.zeros(3))
    s = check.summarize(placeholder)
    assert s.extrinsics_missing
    assert "calibrate floor" in check.summary_warnings(s)[0]
    R, t = look_at(np.array([0.0, -3.0, 9.0]), np.array([0.0, 0.0, 0.0]))
    high = Camera("x", SIZE, K_TRUE, DIST_TRUE, cv2.Rodrigues(R)[0].ravel(), t)
    assert "implausible" in check.summary_warnings(check.summarize(high))[0]


def test_height_at_is_exact_for_a_point_above_the_foot() -> None:
    cam = hall_camera()
    foot = np.array([0.4, 1.5, 0.0])
    head = foot + [0.0, 0.0, 1.63]
    uv = cam.project(np.stack([foot, head]))
    assert check.height_at(cam, uv[0], uv[1]) == pytest.approx(1.63, abs=1e-6)


def test_silhouette_extremes_of_a_rectangle() -> None:
    mask = np.zeros((100, 80), np.uint8)
    mask[20:90, 30:51] = 255
    foot, head = check.silhouette_extremes(mask)
    assert foot == pytest.approx([40.0, 89.5])
    assert head == pytest.approx([40.0, 19.5])
    cut = mask.copy()
    cut[0:20, 30:51] = 255  # head leaves the image: not measurable
    assert check.silhouette_extremes(cut) is None
    tiny = np.zeros_like(mask)
    tiny[40:45, 40:45] = 255
    assert check.silhouette_extremes(tiny) is None


def test_height_from_rendered_silhouettes() -> None:
    cam = hall_camera()
    masks = [
        (i, person_mask(K_TRUE, DIST_TRUE, cam.rvec, cam.tvec, SIZE, x, 1.2, PERSON_HEIGHT))
        for i, x in enumerate(np.linspace(-0.8, 1.4, 10))
    ]
    meas = check.measure_height(cam, masks, skip=0)
    assert meas.n_frames == 10
    assert meas.median_m == pytest.approx(PERSON_HEIGHT, abs=0.03)


def test_height_through_the_silhouette_extractor_on_a_walk() -> None:
    cam = hall_camera()
    masks = list(check.person_masks(enumerate(walking_frames())))
    meas = check.measure_height(cam, masks)
    assert meas.n_frames >= 25
    assert meas.median_m == pytest.approx(PERSON_HEIGHT, abs=0.03)
    assert meas.q75_m - meas.q25_m < 0.02
    # a calibration with the wrong scale (board square mistaken) is caught by the height
    wrong = Camera("hall", SIZE, K_TRUE, DIST_TRUE, cam.rvec, cam.tvec * 0.8)
    off = check.measure_height(wrong, masks)
    assert abs(off.median_m - PERSON_HEIGHT) > 0.25
