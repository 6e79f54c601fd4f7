"""The paper's weight w = Nc / (Ns + Nm) on hand-made masks, over cameras, and on model renders."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from gaitwatch.synth.scene_setups import look_at, side_view
from gaitwatch.tracker.body_model import DOF_INDEX, BodyModel
from gaitwatch.tracker.likelihood import (
    FrameObservation,
    mask_box,
    overlap_score,
    paper_weight,
)
from gaitwatch.tracker.render import project_capsules, render_mask

D = DOF_INDEX
FULL = 10_000.0  # a target height above any mask's: the working resolution is the camera's


def _walking_pose(model: BodyModel) -> np.ndarray:
    """Mid-stride: left leg forward, right leg behind with a bent knee, arms swinging."""
    q = model.neutral(0.1, 0.0, 0.0)
    q[D["l_hip_flexion"]], q[D["l_knee_flexion"]] = 25.0, 8.0
    q[D["r_hip_flexion"]], q[D["r_knee_flexion"]] = -12.0, 35.0
    q[D["r_ankle_flexion"]] = -10.0
    q[D["l_shoulder_flexion"]], q[D["r_shoulder_flexion"]] = -15.0, 15.0
    return model.ground(q[None, :])[0]


def _render(model: BodyModel, cam, q: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    A, B, rA, rB = model.capsules(q[None, :])
    return render_mask(*project_capsules(cam, A, B, rA, rB), cam.size)


def test_paper_weight_values() -> None:
    nc = np.array([100, 0, 50, 7, 30])
    ns = np.array([20, 10, 0, 0, 5])
    nm = np.array([30, 5, 0, 3, 0])
    w = paper_weight(nc, ns, nm)
    np.testing.assert_array_equal(w, [2.0, 0.0, 50.0, 7 / 3, 6.0])
    assert w.dtype == np.float64
    imperfect = ns + nm > 0  # a perfect match divides by 1, so w / (1 + w) is not 1 there
    np.testing.assert_allclose(overlap_score(w)[imperfect], (nc / (nc + ns + nm))[imperfect])


def test_mask_box() -> None:
    mask = np.zeros((40, 60), bool)
    assert mask_box(mask) is None
    mask[5, 7] = mask[30, 52] = mask[12, 20] = True
    assert mask_box(mask) == (7, 5, 52, 30)


@pytest.mark.parametrize(("removed", "added"), [(0, 0), (0, 137), (211, 0), (93, 58)])
def test_hand_made_mask_gives_exact_weight(removed: int, added: int) -> None:
    """Silhouette = the model's own render minus `removed` model pixels plus `added` others."""
    rng = np.random.default_rng(41 + removed + added)
    model = BodyModel(1.72)
    cam = side_view(dist=(0.0, 0.0, 0.0, 0.0)).scaled(0.5)  # 320x240, person ~160 px tall
    q = _walking_pose(model)
    body = _render(model, cam, q)
    n_body = int(body.sum())
    sil = body.copy()
    ys, xs = np.nonzero(body)
    gone = rng.choice(ys.size, removed, replace=False)
    sil[ys[gone], xs[gone]] = False
    # extra pixels next to the body (inside the observed region), never on it
    x0, y0, x1, y1 = mask_box(body)  # type: ignore[misc]
    free = np.zeros_like(body)
    free[y0 + 10 : y1 - 10, x0 - 8 : x1 + 9] = True
    free &= ~body
    fy, fx = np.nonzero(free)
    pick = rng.choice(fy.size, added, replace=False)
    sil[fy[pick], fx[pick]] = True
    obs = FrameObservation.from_masks([sil], [cam], target_px=FULL)
    assert obs.views[0].scale == 1.0
    ((nc, ns, nm),) = obs.counts(model, q[None, :])
    assert (nc[0], ns[0], nm[0]) == (n_body - removed, added, removed)
    w = obs.weights(model, q[None, :])
    expected = (n_body - removed) / max(added + removed, 1)
    assert w.shape == (1,)
    assert w[0] == expected


def test_multi_camera_weight_is_the_mean() -> None:
    rng = np.random.default_rng(42)
    model = BodyModel(1.72)
    q = _walking_pose(model)
    cams = [
        side_view(dist=(0.0, 0.0, 0.0, 0.0)).scaled(0.5),
        look_at((2.5, -2.5, 1.2), (0.0, 0.0, 0.9), size=(320, 240), focal_px=300.0),
        look_at((-3.0, 2.0, 1.5), (0.0, 0.0, 0.9), size=(320, 240), focal_px=320.0),
    ]
    masks = [_render(model, c, q) for c in cams]
    masks[1][np.nonzero(masks[1])[0][:150], np.nonzero(masks[1])[1][:150]] = False
    masks[2] = cv2.dilate(masks[2].astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    obs = FrameObservation.from_masks(masks, cams, target_px=FULL)
    Q = np.stack([q, q + rng.normal(0, 3, q.shape) * (np.arange(31) > 3)])
    per_cam = []
    for view in obs.views:
        single = FrameObservation([view])
        per_cam.append(single.weights(model, Q))
    counts = obs.counts(model, Q)
    np.testing.assert_array_equal(per_cam[0][0], counts[0][0][0])  # a perfect view: w = Nc
    assert counts[1][1][0] == 0 and counts[1][2][0] == 150  # Ns, Nm of the eroded view
    assert counts[2][2][0] == 0 and counts[2][1][0] > 0  # Nm, Ns of the dilated view
    w = obs.weights(model, Q)
    np.testing.assert_allclose(w, np.mean(per_cam, axis=0), rtol=1e-15)
    for cam_counts, wc in zip(counts, per_cam, strict=True):
        np.testing.assert_array_equal(wc, paper_weight(*cam_counts))
    np.testing.assert_allclose(
        obs.overlap(model, Q),
        np.mean([nc / (nc + ns + nm) for nc, ns, nm in counts], axis=0),
    )


def test_true_configuration_scores_higher_than_perturbed_ones() -> None:
    """The weight peaks at the pose the silhouette was rendered from (default working scale)."""
    rng = np.random.default_rng(43)
    model = BodyModel(1.72)
    cam = side_view()  # 640x480 with lens distortion
    q = _walking_pose(model)
    obs = FrameObservation.from_masks([_render(model, cam, q)], [cam])  # person -> ~96 px
    assert 0.25 < obs.views[0].scale < 0.35
    legs = [D[n] for n in ("l_hip_flexion", "l_knee_flexion", "r_hip_flexion", "r_knee_flexion")]
    P = np.repeat(q[None, :], 300, axis=0)
    P[:100, legs] += rng.choice([-1.0, 1.0], (100, 4)) * rng.uniform(8, 20, (100, 4))
    P[100:200, 0] += rng.choice([-1.0, 1.0], 100) * rng.uniform(0.05, 0.15, 100)
    P[200:, 3] += rng.choice([-1.0, 1.0], 100) * rng.uniform(15, 40, 100)
    P = model.ground(model.clamp(P))
    W = obs.weights(model, np.vstack([q[None, :], P]))
    assert np.all(W[1:] < W[0]), (W[0], np.sort(W[1:])[-5:])
    # and a little off is better than far off
    near = q.copy()
    near[legs] += 4.0
    far = q.copy()
    far[legs] += 16.0
    wn, wf = obs.weights(model, model.ground(np.stack([near, far])))
    assert W[0] > wn > wf


def test_working_resolution_scales_mask_and_camera() -> None:
    model = BodyModel(1.72)
    cam = side_view()
    mask = _render(model, cam, _walking_pose(model))
    x0, y0, x1, y1 = mask_box(mask)  # type: ignore[misc]
    obs = FrameObservation.from_masks([mask], [cam], target_px=96.0)
    view = obs.views[0]
    assert view.scale == pytest.approx(96.0 / (y1 - y0 + 1))
    assert view.camera.size == (round(640 * view.scale), round(480 * view.scale))
    assert view.mask.shape == (view.camera.size[1], view.camera.size[0])
    small = cv2.resize(mask.astype(np.uint8) * 255, view.camera.size, interpolation=cv2.INTER_AREA)
    np.testing.assert_array_equal(view.mask, small >= 128)
    assert view.silhouette.area == view.mask.sum()
    # the person is ~96 px tall at working resolution
    box = mask_box(view.mask)
    assert box is not None and abs((box[3] - box[1] + 1) - 96) <= 3
    # a small person is never upscaled
    tiny = np.zeros((480, 640), bool)
    tiny[200:260, 300:320] = True
    assert FrameObservation.from_masks([tiny], [cam]).views[0].scale == 1.0


def test_empty_mask_gives_zero_weight_for_its_camera() -> None:
    model = BodyModel(1.72)
    cams = [side_view(), side_view(name="other")]
    q = _walking_pose(model)
    full = _render(model, cams[0], q)
    obs = FrameObservation.from_masks([full, np.zeros((480, 640), bool)], cams)
    (nc0, ns0, nm0), (nc1, ns1, nm1) = obs.counts(model, q[None, :])
    assert nc1[0] == 0 and ns1[0] == 0 and nm1[0] > 0
    w = obs.weights(model, q[None, :])
    assert w[0] == pytest.approx(0.5 * paper_weight(nc0, ns0, nm0)[0])


def test_a_camera_that_sees_nobody_is_not_drawn_and_weighs_as_if_it_were() -> None:
    """Its Nc is 0 for every configuration, so its weight is 0 unweighed: the frame's weights
    are bit for bit those of weighing it (`FrameObservation._weights`)."""
    rng = np.random.default_rng(3)
    model = BodyModel(1.72)
    q = _walking_pose(model)
    cams = [
        side_view(),
        look_at((2.5, -2.5, 1.2), (0.0, 0.0, 0.9), size=(320, 240), focal_px=300.0),
        look_at((-3.0, 2.0, 1.5), (0.0, 0.0, 0.9), size=(320, 240), focal_px=320.0),
    ]
    masks = [_render(model, c, q) for c in cams]
    masks[1] = np.zeros_like(masks[1])  # the person outside this camera's image
    Q = q + rng.normal(0, 4, (300, 31)) * (np.arange(31) > 3)
    obs = FrameObservation.from_masks(masks, cams)
    every = [paper_weight(*c) for c in obs.counts(model, Q)]  # every camera drawn
    assert not every[1].any() and every[0].any() and every[2].any()
    np.testing.assert_array_equal(obs.weights(model, Q), np.mean(every, axis=0))
    nobody = FrameObservation.from_masks([np.zeros_like(m) for m in masks], cams)
    np.testing.assert_array_equal(nobody.weights(model, Q), np.zeros(300))


def test_mask_size_mismatch_names_the_camera() -> None:
    cams = [side_view(name="hallway"), side_view(name="kitchen")]
    good = np.zeros((480, 640), bool)
    with pytest.raises(ValueError, match=r"camera 'kitchen'.*640x360.*640x480"):
        FrameObservation.from_masks([good, np.zeros((360, 640), bool)], cams)
    with pytest.raises(ValueError, match="camera 'hallway'"):
        FrameObservation.from_masks([good.T, good], cams)
    with pytest.raises(ValueError, match="1 masks for 2 cameras"):
        FrameObservation.from_masks([good], cams)


def test_weights_equal_the_plain_path_on_random_particles() -> None:
    """`FrameObservation.weights` (the fused kernel) against the weights of the plain path,
    projection and a row-at-a-time count per camera, then w = Nc / (Ns + Nm) and the mean:
    equal to the last bit on 2000 particles around a walker seen by two cameras."""
    from gaitwatch.tracker.render import overlap_counts, project_capsule_points

    rng = np.random.default_rng(20)
    model = BodyModel(1.72)
    q = _walking_pose(model)
    cams = [
        side_view(),
        look_at((2.5, -2.5, 1.2), (0.0, 0.0, 0.9), size=(640, 480), focal_px=600.0),
    ]
    masks = [_render(model, c, q) for c in cams]
    masks[1] = cv2.dilate(masks[1].astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    obs = FrameObservation.from_masks(masks, cams)  # scaled to 96 px, as the tracker does
    assert all(v.scale < 1.0 for v in obs.views)
    sigma = np.where(np.arange(31) < 3, 0.05, 6.0)
    Q = model.ground(model.clamp(q + rng.normal(0.0, 1.0, (2000, 31)) * sigma))
    P, ia, ib, rA, rB = model.capsule_points(Q)
    per_cam = []
    for v in obs.views:
        a, b, ra, rb = project_capsule_points(v.camera, P, ia, ib, rA, rB)
        per_cam.append(paper_weight(*overlap_counts(v.silhouette, a, b, ra, rb)))
    want = np.mean(per_cam, axis=0)
    got = obs.weights(model, Q)
    np.testing.assert_array_equal(got, want)
    assert np.ptp(got) > 0.5 and np.argmax(got) != np.argmin(got)  # the particles differ


def _screened_scene(keep: int) -> tuple[BodyModel, list, list, np.ndarray]:  # type: ignore[type-arg]
    """A walker seen by two cameras and 2000 particles around them (as the tracker weighs)."""
    rng = np.random.default_rng(21)
    model = BodyModel(1.72)
    q = _walking_pose(model)
    cams = [
        side_view(),
        look_at((2.5, -2.5, 1.2), (0.0, 0.0, 0.9), size=(640, 480), focal_px=600.0),
    ]
    masks = [_render(model, c, q) for c in cams]
    sigma = np.where(np.arange(31) < 3, 0.05, 6.0)
    Q = model.ground(model.clamp(q + rng.normal(0.0, 1.0, (2000, 31)) * sigma))
    return model, cams, masks, Q


def test_screened_weights_are_the_fine_ones_of_the_coarse_best() -> None:
    """Screen coarse, score fine: the coarse resolution's `keep` heaviest get the working
    resolution's weight bit for bit, every other particle 0; the coarse weights are those of a
    plain observation at the screening height."""
    keep = 300
    model, cams, masks, Q = _screened_scene(keep)
    plain = FrameObservation.from_masks(masks, cams)
    screened = FrameObservation.from_masks(masks, cams, screen_px=48.0, screen_keep=keep)
    assert screened.coarse is not None
    for fine, rough in zip(screened.views, screened.coarse.views, strict=True):
        assert rough.scale == pytest.approx(0.5 * fine.scale)  # the person 48 px tall, not 96
    fine_w = plain.weights(model, Q)
    rough_w = FrameObservation.from_masks(masks, cams, target_px=48.0).weights(model, Q)
    got = screened.weights(model, Q)
    kept = np.flatnonzero(got)
    best = np.argsort(-rough_w, kind="stable")[:keep]
    assert set(kept) <= set(best) and kept.size >= keep - 5  # a kept particle may weigh 0
    np.testing.assert_array_equal(got[best], fine_w[best])
    assert np.all(got[np.setdiff1d(np.arange(Q.shape[0]), best)] == 0.0)
    # the screen keeps the heaviest: the fine best is among them
    assert int(np.argmax(fine_w)) in set(best)
    # the counts (the estimate's overlap, the build) stay the working resolution's
    for a, b in zip(screened.counts(model, Q[:50]), plain.counts(model, Q[:50]), strict=True):
        for x, y in zip(a, b, strict=True):
            np.testing.assert_array_equal(x, y)


def test_small_batches_and_large_keeps_are_not_screened() -> None:
    """A batch of at most SCREEN_MIN_FACTOR x keep particles, and so any keep >= N, weighs
    every particle at the working resolution: exactly today's weights."""
    from gaitwatch.tracker.likelihood import SCREEN_MIN_FACTOR

    model, cams, masks, Q = _screened_scene(0)
    want = FrameObservation.from_masks(masks, cams).weights(model, Q)
    for keep in (Q.shape[0] // SCREEN_MIN_FACTOR, Q.shape[0], 10 * Q.shape[0]):
        obs = FrameObservation.from_masks(masks, cams, screen_px=48.0, screen_keep=keep)
        np.testing.assert_array_equal(obs.weights(model, Q), want)


def test_screening_refuses_bad_settings_and_skips_small_people() -> None:
    model, cams, masks, _ = _screened_scene(0)
    with pytest.raises(ValueError, match=r"screen_px=96.0.*below target_px=96.0"):
        FrameObservation.from_masks(masks, cams, screen_px=96.0, screen_keep=10)
    with pytest.raises(ValueError, match="screen_keep=0"):
        FrameObservation.from_masks(masks, cams, screen_px=48.0, screen_keep=0)
    # a person smaller than the screening height in every camera: nothing to screen with
    tiny = np.zeros((480, 640), bool)
    tiny[200:240, 300:315] = True
    obs = FrameObservation.from_masks([tiny, tiny], cams, screen_px=48.0, screen_keep=10)
    assert obs.coarse is None
