"""view_check.ViewAgreement: cameras in the calibration's order put the person at one place."""

from __future__ import annotations

import numpy as np

from gaitwatch.synth.scene_setups import two_views
from gaitwatch.tracker.body_model import BodyModel
from gaitwatch.tracker.render import project_capsules, render_mask
from gaitwatch.tracker.view_check import MIN_FRAMES, VIEWS_APART_M, ViewAgreement
from tests.utils.model_walk import model_walk

FRAMES = 36  # 0.9 m/s from x = -1.6 m to the middle of both views


def _views() -> tuple[list, list[list[np.ndarray]]]:  # type: ignore[type-arg]
    """Two cameras 90 degrees apart and FRAMES frames of a walk through the middle of both."""
    model = BodyModel(1.72)
    cams = two_views()
    Q = model_walk(model, FRAMES, x0=-1.6)
    A, B, rA, rB = model.capsules(Q)
    per_cam = []
    for cam in cams:
        a, b, ra, rb = project_capsules(cam, A, B, rA, rB)
        per_cam.append([render_mask(a, b, ra, rb, cam.size, n=i) for i in range(FRAMES)])
    return cams, [[per_cam[c][i] for c in range(len(cams))] for i in range(FRAMES)]


def test_cameras_in_order_agree_and_exchanged_ones_do_not() -> None:
    """Exchanged, these mirror-image cameras put the person at mirror-image points: 2|x| apart."""
    cams, frames = _views()
    in_order, exchanged = ViewAgreement(cams), ViewAgreement(cams)
    for masks in frames:
        in_order.observe(masks)
        exchanged.observe(masks[::-1])
    apart = in_order.median_apart_m()
    assert apart is not None and apart < 0.4 < VIEWS_APART_M
    swapped = exchanged.median_apart_m()
    assert swapped is not None and swapped > VIEWS_APART_M


def test_too_few_whole_frames_or_one_camera_tell_nothing() -> None:
    cams, frames = _views()
    one = ViewAgreement(cams[:1])
    for masks in frames:
        one.observe(masks[:1])
    assert one.median_apart_m() is None  # one camera: nothing to agree with
    check = ViewAgreement(cams)
    cut = [np.zeros_like(m) for m in frames[0]]
    cut[0][: frames[0][0].shape[0] // 2] = True  # a blob cut by the image border
    whole = frames[-MIN_FRAMES:]  # the walk's last frames are whole in both views
    for masks in [*whole[:-1], None, cut]:
        check.observe(masks)
    assert len(check.apart) == MIN_FRAMES - 1
    assert check.median_apart_m() is None
    check.observe(whole[-1])
    assert check.median_apart_m() is not None
