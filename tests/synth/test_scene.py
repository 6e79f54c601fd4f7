"""The test-scene renderer and its camera set-ups: truth where the person is, noise as asked."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from gaitwatch.synth.normative_walk import simulate_walk
from gaitwatch.synth.scene import BodyShape, Room, render_scene
from gaitwatch.synth.scene_setups import look_at, perturb, side_view, two_views


@pytest.fixture(scope="module")
def walk():
    return simulate_walk(2.0, 20.0, start_xy=(-1.2, 0.0))


@pytest.fixture(scope="module")
def side_scene(walk):
    return render_scene(walk.points, [side_view()], rng=np.random.default_rng(11), lead_in_frames=6)


def test_frames_masks_and_truth_have_matching_shapes(side_scene, walk):
    s = side_scene
    assert s.n_frames == 6 + 40
    assert s.frames[0].shape == (46, 480, 640, 3) and s.frames[0].dtype == np.uint8
    assert s.masks[0].shape == (46, 480, 640) and s.masks[0].dtype == bool
    assert s.backgrounds[0].shape == (480, 640, 3)
    assert np.all(np.isnan(s.points["sacrum"][:6]))
    np.testing.assert_array_equal(s.points["l_knee"][6:], walk.points["l_knee"])


def test_true_mask_covers_the_projected_body(side_scene):
    s, cam = side_scene, side_scene.cameras[0]
    for i in range(s.lead_in_frames, s.n_frames):
        for name in ("sacrum", "neck", "head", "l_knee", "r_knee", "l_ankle", "r_ankle"):
            u, v = np.round(cam.project(s.points[name][i])).astype(int)
            if 0 <= u < 640 and 0 <= v < 480:
                assert s.masks[0][i, v, u], (i, name)
        # nothing far from the body is marked: the mask lies within the body's padded box
        uv = cam.project(np.stack([p[i] for p in s.points.values()]))
        ys, xs = np.nonzero(s.masks[0][i])
        assert xs.min() >= uv[:, 0].min() - 40 and xs.max() <= uv[:, 0].max() + 40
        assert ys.min() >= uv[:, 1].min() - 40 and ys.max() <= uv[:, 1].max() + 40


def test_person_fills_the_advertised_part_of_the_side_view(side_scene):
    s = side_scene
    heights = [np.ptp(np.nonzero(m.any(axis=1))[0]) for m in s.masks[0][s.lead_in_frames :]]
    assert 0.6 * 480 <= np.median(heights) <= 0.8 * 480


def test_lead_in_frames_are_the_empty_room_with_sensor_noise(side_scene):
    s = side_scene
    assert not s.masks[0][: s.lead_in_frames].any()
    assert s.masks[0][s.lead_in_frames :].any(axis=(1, 2)).all()
    clean = cv2.GaussianBlur(s.backgrounds[0].astype(np.float32), (0, 0), 0.7)
    diff = s.frames[0][: s.lead_in_frames].astype(np.float32) - clean
    inner = diff[:, 5:-5, 5:-5]
    assert np.std(inner) == pytest.approx(3.0, rel=0.2)  # noise_sigma, with a little flicker
    assert np.percentile(np.abs(inner), 99.99) < 20  # no person-sized change anywhere
    # the person changes the pixels a lot where the true mask is
    i = s.n_frames - 10
    person = np.abs(s.frames[0][i].astype(np.float32) - clean).mean(axis=2)[s.masks[0][i]]
    assert np.median(person) > 25


def test_mask_area_grows_as_the_camera_comes_closer(walk):
    pose = {k: v[20:21] for k, v in walk.points.items()}
    x = float(pose["sacrum"][0, 0])
    areas = []
    grey = [np.full((480, 640, 3), 128, np.uint8)]
    for d in (6.0, 3.5, 2.5):
        cam = look_at((x, -d, 1.0), (x, 0.0, 0.9), focal_px=300.0, dist=(0.0, 0.0, 0.0, 0.0))
        s = render_scene(
            pose, [cam], rng=np.random.default_rng(1), background=grey, lead_in_frames=0
        )
        areas.append(int(s.masks[0][0].sum()))
    assert areas[0] < areas[1] < areas[2]
    # silhouette area scales as 1 / distance^2
    assert areas[2] / areas[0] == pytest.approx((6.0 / 2.5) ** 2, rel=0.15)


def test_body_shape_changes_the_silhouette(walk):
    pose = {k: v[10:12] for k, v in walk.points.items()}
    cams = [side_view()]
    kw = {"background": [np.full((480, 640, 3), 128, np.uint8)], "lead_in_frames": 0}
    slim = render_scene(pose, cams, rng=np.random.default_rng(2), **kw)
    heavy = render_scene(pose, cams, rng=np.random.default_rng(2), body=BodyShape.heavy(), **kw)
    assert heavy.masks[0].sum() > 1.1 * slim.masks[0].sum()
    # the silhouettes of the same skeleton still overlap: same pose, other girths
    assert (heavy.masks[0] & slim.masks[0]).sum() > 0.9 * slim.masks[0].sum()


def test_floor_shadow_darkens_the_floor_beside_the_feet(walk):
    pose = {k: v[15:16] for k, v in walk.points.items()}
    cam = side_view()
    kw = {"lead_in_frames": 0, "noise_sigma": 0.0}
    lit = render_scene(pose, [cam], shadow=False, rng=np.random.default_rng(3), **kw)
    shaded = render_scene(pose, [cam], shadow=True, rng=np.random.default_rng(3), **kw)
    outside = ~shaded.masks[0][0]
    darker = lit.frames[0][0].astype(int).sum(2) - shaded.frames[0][0].astype(int).sum(2)
    assert darker[outside].max() > 60  # a visible shadow ...
    assert (darker[outside] > 15).sum() > 300  # ... of some size
    assert darker[outside].min() >= -3  # that only darkens


def test_two_views_are_ninety_degrees_apart_and_both_see_the_walkway():
    cams = two_views()
    axes = [c.R[2] for c in cams]
    angle = np.degrees(
        np.arccos(np.dot(axes[0][:2], axes[1][:2]) / np.prod([np.linalg.norm(a[:2]) for a in axes]))
    )
    assert angle == pytest.approx(90.0, abs=1.0)
    walk = simulate_walk(1.0, 20.0, start_xy=(0.0, 0.0))
    s = render_scene(walk.points, cams, rng=np.random.default_rng(4), lead_in_frames=0)
    for m in s.masks:
        assert m.any(axis=(1, 2)).all()
    assert [c.table for c in cams] == ["cam_1", "cam_2"]


def test_perturb_is_a_small_exact_calibration_error():
    cam = side_view()
    bad = perturb(cam, np.random.default_rng(5), deg=0.5, mm=10)
    d_rot = cv2.Rodrigues(bad.R @ cam.R.T)[0]
    assert np.degrees(np.linalg.norm(d_rot)) == pytest.approx(0.5, abs=1e-6)
    assert np.linalg.norm(bad.center - cam.center) == pytest.approx(0.010, abs=1e-9)
    shift = np.linalg.norm(
        bad.project(np.array([0.0, 0.0, 0.9])) - cam.project(np.array([0.0, 0.0, 0.9]))
    )
    assert 0.5 < shift < 15


def test_bad_inputs_are_named(walk):
    pts = dict(walk.points)
    del pts["l_toe"]
    with pytest.raises(ValueError, match="l_toe"):
        render_scene(pts, [side_view()], rng=np.random.default_rng(0))
    far = look_at((0.0, -9.0, 1.0), (0.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="outside the room"):
        render_scene(walk.points, [far], rng=np.random.default_rng(0), background=Room())
    bg = np.zeros((10, 10, 3), np.uint8)
    with pytest.raises(ValueError, match="does not fit camera"):
        render_scene(walk.points, [side_view()], rng=np.random.default_rng(0), background=[bg])


def test_absent_person_frames_render_empty(walk):
    pts = {k: v[:6].copy() for k, v in walk.points.items()}
    for v in pts.values():
        v[2:4] = np.nan
    s = render_scene(pts, [side_view()], rng=np.random.default_rng(6), lead_in_frames=0)
    assert not s.masks[0][2:4].any()
    assert np.all(np.isnan(s.points["sacrum"][2:4]))


def test_written_scene_decodes_with_the_right_frames_calibration_and_truth(tmp_path):
    import tomllib

    from gaitwatch.daemon.scene_files import read_ground_truth, write_scene
    from gaitwatch.tracker.camera import parse_calibration

    walk = simulate_walk(1.0, 20.0, start_xy=(-0.3, 0.0))
    cams = two_views(size=(320, 240))
    scene = render_scene(walk.points, cams, rng=np.random.default_rng(8), lead_in_frames=4)
    told = [perturb(c, np.random.default_rng(9)) for c in cams]
    paths = write_scene(
        scene, tmp_path / "s", fps=20.0, events=walk.events, params=walk.params, calibration=told
    )
    assert [p.name for p in paths.videos] == ["front.mp4", "back.mp4"]
    for video, frames in zip(paths.videos, scene.frames, strict=True):
        cap = cv2.VideoCapture(str(video))
        assert cap.get(cv2.CAP_PROP_FPS) == pytest.approx(20.0)
        got = []
        while True:
            ok, f = cap.read()
            if not ok:
                break
            got.append(f)
        cap.release()
        assert len(got) == 24
        assert got[0].shape == (240, 320, 3)
        # lossy, but the same pictures
        assert np.mean(np.abs(np.stack(got).astype(int) - frames.astype(int))) < 8
    back = parse_calibration(tomllib.loads(paths.calibration.read_text()))
    assert [c.name for c in back] == ["front", "back"]
    np.testing.assert_allclose(back[1].tvec, told[1].tvec)
    truth = read_ground_truth(paths.ground_truth)
    assert truth["lead_in_frames"] == 4 and truth["videos"] == ["front.mp4", "back.mp4"]
    assert truth["points"]["l_ankle"].shape == (24, 3)
    np.testing.assert_allclose(truth["points"]["l_ankle"][4:], walk.points["l_ankle"], atol=1e-6)
    assert np.all(np.isnan(truth["points"]["sacrum"][:4]))
    np.testing.assert_allclose(truth["events"]["r_heel_strike"], walk.events["r_heel_strike"] + 0.2)
    assert truth["params"]["cadence_spm"] == pytest.approx(walk.params["cadence_spm"])


def test_treadmill_walk_is_put_on_the_walkway_at_its_belt_speed():
    from gaitwatch.synth.scene_setups import complete_points, walkway_walk

    walk = simulate_walk(3.0, 60.0, heading_rad=0.4, rng=np.random.default_rng(12))
    t = np.arange(180) / 60.0
    heading = np.array([np.cos(0.4), np.sin(0.4), 0.0])
    # the same walk on a treadmill: the body stays put, the belt carries the feet back
    tread = {k: v - 1.2 * t[:, None] * heading for k, v in walk.points.items()}
    # a trial without arms, heels or head, as many mocap files are
    for name in ("head", "l_elbow", "r_elbow", "l_wrist", "r_wrist", "l_heel", "r_heel"):
        tread[name] = np.full((180, 3), np.nan)
    placed = walkway_walk(tread, 60.0, treadmill=True, fps_out=20.0, seconds=8.0)
    assert all(p.shape == (160, 3) and np.all(np.isfinite(p)) for p in placed.values())
    sac = placed["sacrum"]
    tt = np.arange(160) / 20.0
    assert np.polyfit(tt, sac[:, 0], 1)[0] == pytest.approx(1.2, rel=0.03)  # along +x
    assert abs(np.mean(sac[:, 1])) < 1e-9 and np.ptp(sac[:, 1]) < 0.1
    assert 0.5 * (sac[:, 0].min() + sac[:, 0].max()) == pytest.approx(0.0, abs=1e-9)
    assert min(float(p[:, 2].min()) for p in placed.values()) >= -1e-9
    # the completed points sit where a body has them
    full = complete_points(walk.points)
    assert np.all(full["head"][:, 2] > full["neck"][:, 2])
    made = complete_points({k: v for k, v in tread.items() if np.all(np.isfinite(v))})
    assert np.all(made["head"][:, 2] > made["neck"][:, 2] + 0.1)
    assert np.all(np.linalg.norm(made["l_wrist"] - made["l_shoulder"], axis=1) > 0.25)
    assert np.all(made["l_heel"][:, 2] < made["l_ankle"][:, 2])


def test_mocap_scene_factory_renders_and_caches_a_treadmill_trial(shared_data):
    from tests.utils.scenes import mocap_scene

    paths, truth = mocap_scene("subject01_walk1", setup="side", seconds=5.0)
    assert truth["treadmill"] is True and 1.6 < truth["height_m"] < 2.0
    assert truth["points"]["sacrum"].shape == (20 + 100, 3)
    sac = truth["points"]["sacrum"][20:]
    assert np.ptp(sac[:, 0]) > 4.0  # walks across the view, off the treadmill
    cap = cv2.VideoCapture(str(paths.videos[0]))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 120
    cap.release()
    again, _ = mocap_scene("subject01_walk1", setup="side", seconds=5.0)
    assert again.directory == paths.directory
    assert truth["events"] == {}  # lengthened: no force plate under the repeated cycles
    _, whole = mocap_scene("subject01_walk1", setup="side")
    # force-plate heel strikes (README: right 0.618 s, 1.853 s) after the 1 s lead-in
    np.testing.assert_allclose(whole["events"]["r_heel_strike"], [1.618, 2.853], atol=0.002)
    k = round(1.618 * 20)
    heel = whole["points"]["r_heel"]
    assert abs(heel[k + 1, 0] - heel[k + 3, 0]) < 0.02  # the belt's motion is compensated
