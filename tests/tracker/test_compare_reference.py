"""scripts/compare_reference.py: the swap-tolerant pixel comparison, on synthetic inputs.

No MediaPipe: the references here are made by projecting known points and
moving them by known amounts, so every expected number is exact.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from gaitwatch.tracker.camera import Camera

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "compare_reference.py"


@pytest.fixture(scope="module")
def cr():
    spec = importlib.util.spec_from_file_location("compare_reference", SCRIPT)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["compare_reference"] = mod  # dataclasses resolve the module by name
    spec.loader.exec_module(mod)
    return mod


def _side_camera() -> Camera:
    # 1.1 m up, 4 m from the line x, looking along +y (as the sarwesh hand calibration)
    K = np.array([[1500.0, 0, 960], [0, 1500, 540], [0, 0, 1]])
    return Camera(
        "side", (1920, 1080), K, np.zeros(4), np.array([np.pi / 2, 0, 0]), np.array([0.0, 1.1, 4.0])
    )


def test_swapped_frames_scored_with_the_legs_exchanged(cr):
    rng = np.random.default_rng(0)
    T = 10
    tracked = rng.uniform(200, 900, (T, 6, 2))
    ref = tracked.copy()
    flip = np.arange(T) % 3 == 0
    ref[flip] = tracked[flip][:, list(cr.SWAP)]  # the reference's labels flipped
    ref[:, :, 0] += 3.0
    ref[:, :, 1] += 4.0  # every joint 5 px off
    s = cr.swap_tolerant_errors(tracked, ref, np.ones((T, 6), bool))
    assert np.array_equal(s.swapped, flip)
    np.testing.assert_allclose(s.errors, 5.0)
    np.testing.assert_allclose(s.delta[..., 0], -3.0)
    np.testing.assert_allclose(s.delta[..., 1], -4.0)
    assert np.nanmedian(s.as_labelled[flip]) > 50  # as labelled, flipped frames are far off


def test_invisible_reference_joints_left_out(cr):
    tracked = np.zeros((2, 6, 2))
    ref = np.zeros((2, 6, 2))
    ref[:, 4] = [0.0, 300.0]  # a wild l_ankle...
    valid = np.ones((2, 6), bool)
    valid[0, 4] = False  # ...not visible in frame 0
    s = cr.swap_tolerant_errors(tracked, ref, valid)
    assert np.isnan(s.errors[0, 4]) and np.nanmax(s.errors[0]) == 0.0
    # frame 1 counts it; exchanging the legs moves 300 px to r_ankle, no better: labels kept
    assert not s.swapped[1] and s.errors[1, 4] == 300.0


def test_person_height_from_nose_to_lower_heel(cr):
    nose = np.array([100.0, np.nan, 120.0, 90.0])
    heels = np.array([[800.0, 780.0], [810.0, 800.0], [np.nan, 830.0], [np.nan, np.nan]])
    assert cr.person_height_px(nose, heels) == pytest.approx(705.0)  # median of 700, 710
    assert cr.person_height_px(np.array([np.nan]), np.array([[1.0, 2.0]])) is None


def test_summary_percentages_and_worst_frames(cr):
    T = 5
    err = np.full((T, 6), 10.0)
    err[3] = [10, 10, 10, 10, 10, 70]  # frame 3: one ankle 70 px off
    s = cr.Scores(errors=err, swapped=np.zeros(T, bool), as_labelled=err, delta=np.zeros((T, 6, 2)))
    r = cr.summarize(s, np.arange(100, 100 + T), person_px=500.0, worst=2, target_pct=3.0)
    assert r["overall"]["median_pct"] == 2.0 and r["overall"]["n"] == 30
    assert r["per_joint"]["r_ankle"]["p90_pct"] == pytest.approx(100 * 46 / 500, abs=0.01)
    assert r["worst_frames"][0]["frame"] == 103
    assert r["worst_frames"][0]["worst_joint"] == "r_ankle"
    assert r["worst_frames"][0]["worst_joint_pct"] == 14.0
    assert r["frames_within_target_pct"] == 80.0  # frame 3's mean, 20 px, is over 8 % of 500


def test_compare_projects_the_tracked_joints_through_the_levelled_camera(cr):
    cam = _side_camera()
    rows = -6.0  # analyze shifted the camera's rows by this before tracking
    lev_cam = cam.shifted_rows(rows)
    names = cr.JOINTS
    world = {
        "l_hip": [0.0, 0.1, 0.9],
        "r_hip": [0.0, -0.1, 0.9],
        "l_knee": [0.05, 0.1, 0.5],
        "r_knee": [-0.05, -0.1, 0.5],
        "l_ankle": [0.1, 0.1, 0.1],
        "r_ankle": [-0.1, -0.1, 0.1],
    }
    frames, ref_frames = [], []
    for i in range(20):
        pts = {n: [p[0] + 0.03 * i, p[1], p[2]] for n, p in world.items()}
        frames.append({"index": i, "points": pts})
        uv = {n: lev_cam.project(np.array(pts[n])) for n in names}
        labels = [cr.JOINTS[j] for j in cr.SWAP] if i % 2 else list(names)  # flips every other
        ref_pts = {
            lab: [uv[n][0] + 6.0, uv[n][1] + 8.0, 0.9] for lab, n in zip(labels, names, strict=True)
        }
        ref_pts |= {
            "nose": [uv["l_hip"][0], 100.0, 0.9],
            "l_heel": [0.0, 600.0, 0.9],
            "r_heel": [0.0, 590.0, 0.9],
        }
        if i != 7:  # the reference misses frame 7
            ref_frames.append({"index": i, "points": ref_pts})
    analysis = {
        "frames_read": 25,
        "frames": frames,
        "floor_level": {"offset_rows": rows, "tilt_deg": 0.2, "applied": True},
    }
    ref = {"size": [1920, 1080], "frames_read": 25, "frames": ref_frames}
    r = cr.compare(
        ref,
        analysis,
        cr.tracked_camera([cam], analysis, 0),
        min_visibility=0.5,
        person_px=None,
        frame_range=None,
        worst=3,
    )
    assert r["person_px"] == 500.0
    assert r["overall"]["median_px"] == 10.0 and r["overall"]["median_pct"] == 2.0
    assert r["per_kind"]["knee"]["bias_px"] == [-6.0, -8.0]
    assert r["frames_swapped"] == 9  # the odd frames but 7, which the reference misses
    assert r["coverage"] == {
        "frames": 25,
        "reference": 19,
        "tracked": 20,
        "both": 19,
        "tracked_of_reference_pct": 100.0,
        "range": [0, 24],
    }
    # the camera as calibrated, without the levelling's shift, is 6 rows off besides
    r0 = cr.compare(
        ref, analysis, cam, min_visibility=0.5, person_px=None, frame_range=(0, 9), worst=3
    )
    assert r0["overall"]["median_px"] == pytest.approx(np.hypot(6.0, 2.0), abs=0.05)
    assert r0["coverage"]["both"] == 9


def test_size_mismatch_refused_with_the_fix(cr):
    cam = _side_camera()
    with pytest.raises(SystemExit, match="1280x720 video but camera cam_1 is 1920x1080"):
        cr.compare(
            {"size": [1280, 720], "frames": []},
            {"frames": []},
            cam,
            min_visibility=0.5,
            person_px=None,
            frame_range=None,
            worst=3,
        )


def test_leg_span_ratio_ignores_labels(cr):
    t = np.zeros((3, 6, 2))
    t[:, :2, 1] = 100.0
    t[:, 4:, 1] = 400.0
    r = t.copy()
    r[:, 4:, 1] = 350.0
    r[1] = r[1][list(cr.SWAP)]  # flipped labels: same span
    r[2, 0, 1] = np.nan  # no reference hip: frame left out
    assert cr.leg_span_ratio(t, r, np.ones((3, 6), bool)) == pytest.approx(1.2)
