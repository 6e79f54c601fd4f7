"""A lone camera's tilt error, read off where the floor meets the silhouettes, and undone."""

from __future__ import annotations

import numpy as np
import pytest

from gaitwatch.synth.normative_walk import angle_curve
from gaitwatch.synth.scene_setups import side_view, two_views
from gaitwatch.tracker import TrackerConfig
from gaitwatch.tracker.body_model import DOF_INDEX, BodyModel
from gaitwatch.tracker.floor_level import (
    MAX_LEVEL_DEG,
    MIN_LEVEL_FRAMES,
    Levelling,
    camera_row_offset,
    floor_row_offset,
    level_cameras,
)
from gaitwatch.tracker.render import project_capsules, render_mask

D = DOF_INDEX
HEIGHT = 1.72
FPS = 20.0


def _walk(model: BodyModel, n: int) -> np.ndarray:
    """(n, 31) grounded configurations of a 1 m/s walk along +x by the normative curves."""
    t = np.arange(n) / FPS
    phase = (t * 100.0 / 120.0) % 1.0
    Q = np.repeat(model.neutral(-1.0, 0.0, 0.0)[None, :], n, axis=0)
    Q[:, 0] += 1.0 * t
    for side, offset in (("l", 0.0), ("r", 0.5)):
        p = (phase + offset) % 1.0
        for joint in ("hip", "knee", "ankle"):
            Q[:, D[f"{side}_{joint}_flexion"]] = angle_curve(joint, p)
    return model.ground(model.clamp(Q))


def _masks(model: BodyModel, cam, Q: np.ndarray) -> list[np.ndarray]:  # type: ignore[no-untyped-def]
    A, B, rA, rB = model.capsules(Q)
    a, b, ra, rb = project_capsules(cam, A, B, rA, rB)
    return [render_mask(a, b, ra, rb, cam.size, n=i) for i in range(Q.shape[0])]


def _drawn_height(cam, mask: np.ndarray, q: np.ndarray) -> float:  # type: ignore[no-untyped-def]
    rows = np.flatnonzero(mask.any(axis=1))
    return float((rows[-1] - rows[0] + 1) / cam.K[1, 1] * float(cam.depth(q[None, :3])[0]))


def test_floor_row_offset_measures_a_calibrations_tilt_error_in_rows() -> None:
    """A calibration that puts the image 5 rows off says so, and the shifted camera agrees."""
    model = BodyModel(HEIGHT)
    cam = side_view()
    q = model.ground(model.neutral(0.0, 0.0, 0.0)[None, :])[0]
    mask = _masks(model, cam, q[None, :])[0]
    drawn = _drawn_height(cam, mask, q)
    near = model.shape.hip_half_width  # the feet are under the hips
    # the right calibration: the near foot meets the floor within a few rows of
    # the silhouette's lowest (the model's own apparent height is not exactly `drawn`)
    right = floor_row_offset(cam, mask, q[:3], drawn, near)
    assert right is not None and abs(right) < 3.0
    # a calibration whose image sits 5 rows too high (a tilt error of 0.4 degrees),
    # asked with the root 0.2 m off in depth: the offset does not depend on it
    told = cam.shifted_rows(-5.0)
    off = floor_row_offset(told, mask, q[:3] + [0.0, 0.2, 0.0], drawn, near)
    assert off is not None and off - right == pytest.approx(5.0, abs=0.5)
    fixed = told.shifted_rows(off - right)
    again = floor_row_offset(fixed, mask, q[:3], drawn, near)
    assert again == pytest.approx(right, abs=0.5)
    np.testing.assert_allclose(fixed.project(q[None, :3]), cam.project(q[None, :3]), atol=0.5)
    # a person cut by the border tells nothing
    cut = mask.copy()
    cut[-1, :] = mask.any(axis=0)
    assert floor_row_offset(cam, cut, q[:3], drawn, near) is None


def test_level_cameras_puts_a_tilted_single_camera_back_within_a_row() -> None:
    """Over a walk, a camera told 6 rows too high or 4 too low is levelled back to the truth's."""
    model = BodyModel(HEIGHT)
    cam = side_view()
    masks = _masks(model, cam, _walk(model, 24))
    frames = [[m] for m in masks]
    levelled = {}
    for error in (0.0, -6.0, 4.0):
        told = cam.shifted_rows(error)
        lv = level_cameras([told], frames, HEIGHT)
        assert lv.applied and lv.offset_rows is not None and lv.tilt_deg is not None
        assert abs(lv.tilt_deg) < 1.0
        levelled[error] = lv.cameras[0].K[1, 2] - cam.K[1, 2]  # rows left off the truth
    # the model's own silhouettes stand a little off the person of height H the
    # levelling assumes; that bias is the same whatever the tilt error
    bias = levelled[0.0]
    assert abs(bias) < 3.0
    for error in (-6.0, 4.0):
        assert levelled[error] == pytest.approx(bias, abs=1.0)
    # 40 rows (about 4 degrees) is no small tilt error: measured, said, not applied
    told = cam.shifted_rows(-40.0)
    lv = level_cameras([told], frames, HEIGHT)
    assert lv.offset_rows == pytest.approx(40.0 + bias, abs=1.5)
    assert lv.tilt_deg is not None and lv.tilt_deg > MAX_LEVEL_DEG
    assert not lv.applied and lv.cameras == [told]


def test_level_cameras_leaves_two_views_short_walks_and_the_option_off_alone() -> None:
    model = BodyModel(HEIGHT)
    cam = side_view()
    masks = _masks(model, cam, _walk(model, MIN_LEVEL_FRAMES + 2))
    told = cam.shifted_rows(-6.0)
    # too few frames with a whole person: no claim
    empty = np.zeros_like(masks[0])
    few = [[m] for m in masks[: MIN_LEVEL_FRAMES - 1]] + [[empty]] * 5 + [None]
    assert level_cameras([told], few, HEIGHT) == Levelling([told])
    assert camera_row_offset([f[0] for f in few if f is not None], told, HEIGHT, 0.08) is None
    # switched off
    frames = [[m] for m in masks]
    off = TrackerConfig(floor_level=False)
    assert level_cameras([told], frames, HEIGHT, off) == Levelling([told])
    # two cameras: their views fix the depth between them; neither is moved
    a, b = two_views()
    pair = [[m, m] for m in masks]
    assert level_cameras([a, b], pair, HEIGHT) == Levelling([a, b])
    # the frame budget: no more frames are read than asked for
    seen = []

    def counted():  # type: ignore[no-untyped-def]
        for f in frames:
            seen.append(1)
            yield f

    few_frames = TrackerConfig(floor_level_frames=MIN_LEVEL_FRAMES)
    lv = level_cameras([told], counted(), HEIGHT, few_frames)
    assert lv.applied and len(seen) == MIN_LEVEL_FRAMES
