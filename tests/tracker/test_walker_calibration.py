"""Calibration from a walker: accuracy on rendered walks with a known camera, and the refusals."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from gaitwatch.synth.normative_walk import simulate_walk
from gaitwatch.synth.scene import render_scene
from gaitwatch.synth.scene_setups import look_at, stoop
from gaitwatch.tracker.camera import Camera
from gaitwatch.tracker.walker_calibration import (
    MODEL_TOP_REL,
    body_centres,
    calibrate_outlines,
    calibrate_walker,
    pool_outlines,
    pose_angles,
    silhouette_outlines,
)


def walk_masks(
    *,
    cam_h: float = 1.2,
    tilt_deg: float = 6.0,
    roll_deg: float = 0.0,
    distance_m: float = 3.4,
    focal_px: float = 300.0,
    heading_deg: float = 0.0,
    size: tuple[int, int] = (320, 240),
    seconds: float = 4.0,
    fps: float = 15.0,
    seed: int = 0,
    stoop_deg: float = 0.0,
) -> tuple[list[np.ndarray], Camera]:
    """The renderer's own masks of the normative walk (1.72 m) through a camera aimed at +y,
    the trunk leant ``stoop_deg`` forward about the hips."""
    rng = np.random.default_rng(seed)
    pos = np.array([0.0, -distance_m, cam_h])
    cam = look_at(
        pos, pos + [0.0, 1.0, -np.tan(np.radians(tilt_deg))], size=size, focal_px=focal_px,
        dist=(0.0, 0.0, 0.0, 0.0),
    )  # fmt: skip
    c, s = np.cos(np.radians(roll_deg)), np.sin(np.radians(roll_deg))
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ cam.R
    cam = Camera("t", size, cam.K, cam.dist, cv2.Rodrigues(R)[0].ravel(), -R @ pos, "cam_1")
    hd = np.radians(heading_deg)
    length = 1.2 * seconds
    walk = simulate_walk(
        seconds, fps, speed_mps=1.2, heading_rad=hd, rng=rng,
        start_xy=(-0.5 * length * np.cos(hd), -0.5 * length * np.sin(hd)),
    )  # fmt: skip
    points = stoop(walk.points, stoop_deg) if stoop_deg else walk.points
    scene = render_scene(points, [cam], rng=rng, lead_in_frames=0, noise_sigma=0.0)
    return list(scene.masks[0]), cam


@pytest.fixture(scope="module")
def side_walk() -> tuple[list[np.ndarray], Camera]:
    return walk_masks(roll_deg=1.0)


def test_side_view_with_known_focal_finds_height_tilt_and_roll(side_walk) -> None:
    masks, cam = side_walk
    res = calibrate_walker(masks, cam.size, 1.72, focal_px=300.0, bootstrap=6)
    assert res.refusal is None and res.camera is not None
    tilt, roll = pose_angles(cam)
    assert abs(res.height_m - 1.2) < 0.05
    assert abs(res.pitch_deg - tilt) < 1.5
    assert abs(res.roll_deg - roll) < 1.0
    assert res.focal_given and res.focal_px == pytest.approx(300.0)
    assert set(res.sigma) == {"height_m", "pitch_deg", "roll_deg", "focal_px"}
    assert 0.0 < res.sigma["height_m"] < 0.2
    # the spec's frame: floor z = 0, x along the walk (+x here), the camera on the walk's right
    assert res.camera.center[2] == pytest.approx(res.height_m)
    assert res.camera.R[0] @ [1.0, 0.0, 0.0] > 0.95  # image x runs along the walk
    assert abs(res.camera.center[0]) < 0.3 and res.camera.center[1] < -2.5
    assert res.walk_angle_deg < 10.0


def test_the_same_walk_gives_the_same_camera(side_walk) -> None:
    masks, cam = side_walk
    a = calibrate_walker(masks, cam.size, 1.72, focal_px=300.0, bootstrap=3)
    b = calibrate_walker(iter(masks), cam.size, 1.72, focal_px=300.0, bootstrap=3)
    assert a.camera is not None and b.camera is not None
    np.testing.assert_array_equal(a.camera.tvec, b.camera.tvec)
    assert a.sigma == b.sigma


def test_a_stated_height_2_cm_off_moves_the_camera_height_by_its_share(side_walk) -> None:
    masks, cam = side_walk
    a = calibrate_walker(masks, cam.size, 1.72, focal_px=300.0, bootstrap=0)
    b = calibrate_walker(masks, cam.size, 1.74, focal_px=300.0, bootstrap=0)
    assert b.height_m / a.height_m == pytest.approx(1.74 / 1.72, abs=0.01)
    assert b.pitch_deg == pytest.approx(a.pitch_deg, abs=0.3)


def test_a_side_view_cannot_tell_the_focal_length(side_walk) -> None:
    masks, cam = side_walk
    res = calibrate_walker(masks, cam.size, 1.72, bootstrap=6)
    assert res.camera is None
    assert "focal length cannot be told" in res.refusal and "--hfov" in res.refusal


def test_walks_there_and_back_pool_into_one_tighter_camera() -> None:
    # the same camera, a walk to the right and one back: each leans and leads its own way
    there, cam = walk_masks(tilt_deg=10.0, cam_h=1.5, seed=4)
    back, _ = walk_masks(tilt_deg=10.0, cam_h=1.5, heading_deg=180.0, seed=5)
    alone = [calibrate_outlines(silhouette_outlines(m), cam.size, 1.72, focal_px=300.0)
             for m in (there, back)]  # fmt: skip
    pooled = pool_outlines([silhouette_outlines(m) for m in (there, back)])
    assert pooled.walks is not None and set(pooled.walks.tolist()) == {0, 1}
    res = calibrate_outlines(pooled, cam.size, 1.72, focal_px=300.0)
    assert res.refusal is None and res.camera is not None
    assert res.frames_used == sum(a.frames_used for a in alone)
    assert abs(res.height_m - 1.5) < 0.05
    assert abs(res.pitch_deg - pose_angles(cam)[0]) < 1.0
    assert res.sigma["height_m"] < min(a.sigma["height_m"] for a in alone)
    # x runs the way the first walk went (+x in the world, to the right in the image)
    assert res.camera.R[0] @ [1.0, 0.0, 0.0] > 0.95
    with pytest.raises(ValueError, match="no walks"):
        pool_outlines([])


def _blob(size: tuple[int, int], x: float, top: float, bottom: float) -> np.ndarray:
    """A person-like ellipse from row ``top`` to ``bottom`` centred on column ``x``."""
    w, h = size
    m = np.zeros((h, w), np.uint8)
    half = (bottom - top) / 2
    cv2.ellipse(m, (round(x), round((top + bottom) / 2)), (max(2, round(half / 4)), round(half)),
                0, 0, 360, 1, -1)  # fmt: skip
    return m.astype(bool)


def test_refuses_too_few_frames() -> None:
    size = (320, 240)
    masks = [_blob(size, 60 + 20 * i, 40, 200) for i in range(5)]
    res = calibrate_walker(masks, size, 1.72, focal_px=300.0)
    assert res.camera is None and "only 5 frames" in res.refusal


def test_refuses_feet_cut_by_the_bottom_edge() -> None:
    size = (320, 240)
    masks = [_blob(size, 40 + 10 * i, 60, 260) for i in range(25)]
    res = calibrate_walker(masks, size, 1.72, focal_px=300.0)
    assert res.camera is None and "feet are cut by the bottom" in res.refusal


def test_refuses_a_walk_straight_at_the_camera() -> None:
    size = (320, 240)
    masks = [_blob(size, 160, 90 - 2 * i, 150 + 3 * i) for i in range(25)]
    res = calibrate_walker(masks, size, 1.72, focal_px=300.0)
    assert res.camera is None and "straight at" in res.refusal


def test_refuses_a_walk_too_short_to_tell() -> None:
    size = (320, 240)
    masks = [_blob(size, 150 + i, 40, 200) for i in range(25)]
    res = calibrate_walker(masks, size, 1.72, focal_px=300.0)
    assert res.camera is None and "too short" in res.refusal


def test_bad_numbers_are_errors() -> None:
    size = (320, 240)
    masks = [_blob(size, 60 + 8 * i, 40, 200) for i in range(20)]
    with pytest.raises(ValueError, match="0.5-2.5"):
        calibrate_walker(masks, size, 3.0)
    with pytest.raises(ValueError, match="not both"):
        calibrate_walker(masks, size, 1.7, focal_px=300.0, hfov_deg=60.0)
    with pytest.raises(ValueError, match="the image 640x480"):
        calibrate_walker(masks, (640, 480), 1.7, focal_px=300.0)


def test_outlines_skip_cut_frames_and_count_them() -> None:
    size = (320, 240)
    masks = [_blob(size, 160, 40, 200), _blob(size, 5, 40, 200), _blob(size, 160, -10, 200), None]
    o = silhouette_outlines(masks, size)
    assert list(o.frames) == [0] and (o.cut_side, o.cut_top, o.seen) == (1, 1, 3)
    top = o.hulls[0][:, 1].min()
    assert top == pytest.approx(39.5, abs=1.0)


def test_a_camera_tilted_well_down_reads_its_tilt_along_its_own_verticals() -> None:
    # 25 degrees down: the verticals lean up to 12 degrees at the image's sides, and the head's
    # top read straight up the image left the tilt 1.5 degrees short (docs/tracker-decisions.md)
    masks, cam = walk_masks(cam_h=2.2, tilt_deg=25.0, distance_m=3.0, seed=3)
    res = calibrate_walker(masks, cam.size, 1.72, focal_px=300.0, bootstrap=6)
    assert res.refusal is None and res.camera is not None
    assert abs(res.pitch_deg - pose_angles(cam)[0]) < 1.0
    assert abs(res.height_m - 2.2) < 0.04
    # the model's own uncertainty is in the sigma: never tighter than its head-top share
    assert res.sigma["height_m"] > 2.2 * MODEL_TOP_REL


def test_outlines_keep_the_head_centre_and_pool_it() -> None:
    size = (320, 240)
    masks = [_blob(size, 60 + 10 * i, 40, 200) for i in range(3)]
    o = silhouette_outlines(masks, size)
    assert o.heads is not None and o.heads.shape == (3, 2)
    # the top rows of a centred ellipse: its own column, a few rows below its top
    np.testing.assert_allclose(o.heads[:, 0], [60, 70, 80], atol=0.6)
    assert np.all((o.heads[:, 1] > 40) & (o.heads[:, 1] < 50))
    pooled = pool_outlines([o, o])
    assert pooled.heads is not None and pooled.heads.shape == (6, 2)
    # the body's centre moves toward the image centre, by the near side's share of the depth
    c = np.array([159.5, 119.5])
    moved = body_centres(o, 300.0, c, 1.72)
    assert np.all(np.linalg.norm(moved - c, axis=1) < np.linalg.norm(o.centroids - c, axis=1))


def test_a_stooped_walker_of_stated_standing_height_still_places_the_camera() -> None:
    # the trunk 20 degrees forward brings the head top down: an upright head top read the
    # camera 11-21 cm high on rendered views (docs/tracker-decisions.md)
    masks, cam = walk_masks(cam_h=1.3, tilt_deg=8.0, stoop_deg=20.0, seed=6)
    res = calibrate_walker(masks, cam.size, 1.72, focal_px=300.0, bootstrap=6)
    assert res.refusal is None and res.camera is not None
    assert abs(res.height_m - 1.3) < 0.06
    assert abs(res.pitch_deg - pose_angles(cam)[0]) < 1.5


def test_an_oblique_walk_under_a_steep_camera_tells_the_focal_length_and_the_lean_its_sigma(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # 2.2 m up, 25 degrees down, the walk 30 degrees off the image plane: the focal length is
    # read -0.5 % off (the upright model read it +1.4 % on these masks, +4.6 % on average on
    # segmented 640x480 walks, docs/tracker-decisions.md); the walker's own lean, which one
    # walk cannot tell from the focal length, widens its sigma past the 3 % gate
    from gaitwatch.tracker import walker_calibration as wc

    masks, cam = walk_masks(cam_h=2.2, tilt_deg=25.0, distance_m=4.0, focal_px=210.0,
                            heading_deg=30.0, seconds=5.0, seed=1)  # fmt: skip
    res = calibrate_walker(masks, cam.size, 1.72, bootstrap=8)
    assert abs(res.focal_px / 210.0 - 1.0) < 0.02
    rel = res.sigma["focal_px"] / res.focal_px
    assert 0.02 < rel < 0.05
    assert (res.camera is None) == (rel > wc.MAX_FOCAL_REL_SIGMA)
    if res.camera is None:
        assert "focal length cannot be told" in str(res.refusal)
    monkeypatch.setattr(wc, "MODEL_LEAN_RAD", 0.0)
    tight = calibrate_walker(masks, cam.size, 1.72, bootstrap=8)
    assert tight.focal_px == pytest.approx(res.focal_px)
    assert tight.sigma["focal_px"] < res.sigma["focal_px"]
