"""A camera whose image cuts the walker's feet: pitch and roll from the head-axis lines, the
height from the body model's fit (`gaitwatch.tracker.walker_cut`), on a rendered walk."""

from __future__ import annotations

import numpy as np
import pytest

from gaitwatch.tracker import walker_calibration as wc
from gaitwatch.tracker.walker_calibration import calibrate_walker, pose_angles
from gaitwatch.tracker.walker_cut import (
    MAX_CUT_SHARE,
    PELVIS_MIN,
    _camera,
    _upright,
    bottom_middles,
    calibrate_cut_walker,
    head_row_origin,
)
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
    assert "up to 30 %" in res.detail and "is refused" in res.detail  # what it was measured on
    assert "the legs, not the feet" not in res.detail  # the feet at the edge: round 6's rules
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


def test_a_third_of_the_walker_below_the_edge_still_reads_within_3_cm() -> None:
    # nearer (1.89 m): 30 % of the walker below the edge. Before round 7 the fit started the
    # walker on the floor at the edge and read such cameras 18-21 cm low, the tilt 2.6 short
    masks, cam = walk_masks(cam_h=1.2, tilt_deg=0.0, distance_m=1.89, focal_px=FOCAL, size=SIZE,
                            fps=20.0, seconds=5.0, seed=61)  # fmt: skip
    res = calibrate_cut_walker(lambda: iter(masks), SIZE, 1.72, fps=20.0, focal_px=FOCAL,
                               track_frames=20)  # fmt: skip
    assert res.refusal is None and res.camera is not None, res.refusal
    tilt, roll = pose_angles(cam)
    assert abs(res.height_m - 1.2) < 0.03
    assert abs(res.pitch_deg - tilt) < 1.0 and abs(res.roll_deg - roll) < 1.0
    assert abs(res.height_m - 1.2) < 2 * res.sigma["height_m"]
    assert 1.6 < -res.camera.center[1] < 2.1
    assert "the legs, not the feet, at the edge" in res.detail


def test_more_than_a_third_below_the_edge_is_refused() -> None:
    masks, _ = walk_masks(cam_h=1.2, tilt_deg=0.0, distance_m=1.52, focal_px=FOCAL, size=SIZE,
                          fps=20.0, seconds=5.0, seed=5)  # fmt: skip
    res = calibrate_cut_walker(lambda: iter(masks), SIZE, 1.72, fps=20.0, focal_px=FOCAL,
                               track_frames=20)  # fmt: skip
    # 38 % cut: refused, by the share below the edge or by a fit that never stands upright
    assert res.camera is None and "--calib" in res.refusal
    assert (
        f"more than {MAX_CUT_SHARE:.0%}" in res.refusal
        or "cannot tell the camera's height" in res.refusal
    )


def test_the_fit_starts_under_the_head_row_not_at_the_edge() -> None:
    # a level camera 1.2 m up: the head top (0.988 x 1.72 m) on row 40 puts the walker 1.7 m
    # in front of it, on the column the head is seen in
    cam = _camera(250.0, np.array([159.5, 89.5]), SIZE, 0.0, 0.0, 1.2, None)
    mask = np.zeros((180, 320), bool)
    mask[40:, 150:170] = True
    xy = head_row_origin(cam, mask, 1.72)
    assert xy is not None
    depth = (0.988 * 1.72 - 1.2) / ((89.5 - 39.5) / 250.0)
    assert xy[1] == pytest.approx(depth, rel=1e-6)
    assert xy[0] == pytest.approx((159.5 - 159.5) / 250.0 * depth, abs=1e-9)
    mask[-1] = False  # not cut by the bottom edge: the tracker's own start
    assert head_row_origin(cam, mask, 1.72) is None


def test_the_axis_meets_the_bottom_edge_between_the_legs() -> None:
    legs = np.zeros((180, 320), bool)
    legs[60:, 140:150] = True  # the trailing leg
    legs[60:, 176:186] = True  # the leading one, further from the axis at the edge
    legs[40:60, 140:186] = True
    whole = np.zeros((180, 320), bool)
    whole[40:170, 150:170] = True
    ends = wc.silhouette_outlines([legs, whole], SIZE, keep_cut_bottom=True)
    mid = bottom_middles(ends, 180)
    assert mid[0] == pytest.approx(0.5 * (139.5 + 185.5))
    assert np.isnan(mid[1])


def test_a_crouched_fit_moves_the_height_up_to_where_the_model_stands() -> None:
    h = np.array([1.0, 1.1, 1.2, 1.3, 1.4])
    flat = np.array([0.6, 0.9, 0.9, 0.9, 0.9])  # the overlap stops gaining at 1.195
    crouched = np.array([0.52, 0.45, 0.50, 0.52, 0.53]) * 1.72
    best, _, j = _upright(h, flat, crouched, PELVIS_MIN * 1.72)
    assert best == pytest.approx(1.2 + 0.1 * (PELVIS_MIN - 0.50) / 0.02)
    assert j == 3
    upright = np.full(5, 0.525 * 1.72)  # standing from the edge on: the edge itself
    assert _upright(h, flat, upright, PELVIS_MIN * 1.72)[0] == pytest.approx(
        _upright(h, flat, upright, 0.0)[0]
    )
    never = np.full(5, 0.45 * 1.72)  # crouched everywhere: past the grid's end
    assert _upright(h, flat, never, PELVIS_MIN * 1.72)[2] == len(h)
