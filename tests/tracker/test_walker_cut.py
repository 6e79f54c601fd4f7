"""A camera whose image cuts the walker's feet: pitch and roll from the head-axis lines, the
height from the body model's fit (`gaitwatch.tracker.walker_cut`), on a rendered walk."""

from __future__ import annotations

import numpy as np
import pytest

from gaitwatch.tracker.walker_calibration import calibrate_walker, pose_angles
from gaitwatch.tracker.walker_cut import calibrate_cut_walker
from tests.tracker.test_walker_calibration import walk_masks

pytestmark = pytest.mark.slow

SIZE = (320, 180)  # 16:9, as a phone films
FOCAL = 250.0
FPS = 15.0


@pytest.fixture(scope="module")
def cut_walk() -> tuple[list[np.ndarray], object]:
    """A level camera 1.2 m up, 3.1 m from the walk: the feet just below the bottom edge."""
    masks, cam = walk_masks(cam_h=1.2, tilt_deg=0.0, roll_deg=0.5, distance_m=3.1,
                            focal_px=FOCAL, size=SIZE, fps=FPS, seed=3)  # fmt: skip
    return masks, cam


def test_the_walk_is_cut_and_the_head_foot_lines_refuse_it(cut_walk) -> None:
    masks, _ = cut_walk
    res = calibrate_walker(masks, SIZE, 1.72, focal_px=FOCAL, bootstrap=4)
    assert res.camera is None and res.feet_cut and "feet are cut" in res.refusal


def test_the_body_model_finds_the_height_of_a_camera_that_cuts_the_feet(cut_walk) -> None:
    masks, cam = cut_walk
    res = calibrate_cut_walker(lambda: iter(masks), SIZE, 1.72, fps=FPS, focal_px=FOCAL,
                               track_frames=20)  # fmt: skip
    assert res.refusal is None and res.camera is not None, res.refusal
    tilt, roll = pose_angles(cam)
    assert abs(res.height_m - 1.2) < 0.05
    assert abs(res.pitch_deg - tilt) < 1.0
    assert abs(res.roll_deg - roll) < 1.0
    assert res.method == "body model" and res.focal_source == "given" and res.feet_cut
    # the sigma says how sure: the error within 2 sigma, and tight enough for analyze (12 cm)
    assert abs(res.height_m - 1.2) < 2 * res.sigma["height_m"] + 0.01
    assert 0.0 < res.sigma["height_m"] < 0.12
    assert "body model" in res.detail and "1.2" in res.detail
    assert "cuts more of the walker reads low" in res.detail  # what it was measured on
    # the spec's frame: floor z = 0, x along the walk, the camera about 3 m from it
    assert res.camera.center[2] == pytest.approx(res.height_m)
    assert res.camera.R[0] @ [1.0, 0.0, 0.0] > 0.95
    assert 2.7 < -res.camera.center[1] < 3.5


def test_a_best_fit_at_the_end_of_the_heights_tried_is_refused(cut_walk) -> None:
    masks, _ = cut_walk
    # the person's image at least 1.3 times the visible rows: every camera tried is too high,
    # so the fit's edge is at the grid's start (or the model reaches the head on its toes)
    res = calibrate_cut_walker(lambda: iter(masks), SIZE, 1.72, fps=FPS, focal_px=FOCAL,
                               ratios=(1.3, 1.35, 1.4), track_frames=12)  # fmt: skip
    assert res.camera is None and res.feet_cut and "--calib" in res.refusal
    assert "cannot tell the camera's height" in res.refusal or "on its toes" in res.refusal


def test_without_a_focal_length_a_phone_s_is_assumed_and_said() -> None:
    masks, cam = walk_masks(cam_h=1.2, tilt_deg=0.0, distance_m=3.1, focal_px=250.0, size=SIZE,
                            fps=FPS, seconds=2.0, seed=4)  # fmt: skip
    res = calibrate_cut_walker(lambda: iter(masks), SIZE, 1.72, fps=FPS, track_frames=1,
                               ratios=(1.0,))  # fmt: skip
    # one height tried cannot tell anything: refused, but the focal length is the assumed one
    assert res.camera is None and res.focal_source == "assumed"


def test_too_few_frames_are_refused() -> None:
    size = (320, 180)
    masks = [np.zeros((180, 320), bool) for _ in range(5)]
    for i, m in enumerate(masks):
        m[20:, 100 + 10 * i : 120 + 10 * i] = True
    res = calibrate_cut_walker(lambda: iter(masks), size, 1.72, fps=15.0, focal_px=250.0)
    assert res.camera is None and "only 5 frames" in res.refusal
