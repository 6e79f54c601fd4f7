"""SequenceTracker on a walk rendered from the body model itself; silhouette-driven root motion."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from gaitwatch.synth.scene_setups import side_view, two_views
from gaitwatch.tracker import FrameEstimate, Tracker, TrackerConfig
from gaitwatch.tracker.body_model import DOF_INDEX, BodyModel
from gaitwatch.tracker.geometry import (
    apparent_height_depth,
    body_origin,
    lateral_shift,
    silhouette_columns,
    travel_axis_offset,
)
from gaitwatch.tracker.ipf import IPFConfig
from gaitwatch.tracker.joints import JOINT_INDEX, JOINTS, LOWER_BODY, mirror_name
from gaitwatch.tracker.likelihood import mask_box
from gaitwatch.tracker.pipeline import SequenceTracker
from gaitwatch.tracker.render import project_capsules, render_mask
from gaitwatch.tracker.stages import FrameState, heading
from tests.utils.model_walk import model_walk

D = DOF_INDEX
LB = [JOINT_INDEX[n] for n in LOWER_BODY]
LB_SWAPPED = [JOINT_INDEX[mirror_name(n)] for n in LOWER_BODY]
HEIGHT = 1.72
FPS = 20.0
WALK_FRAMES = 20
GAP_FRAMES = 2
REENTRY_FRAMES = 6


def _walk(model: BodyModel, n: int, x0: float, t0: float = 0.0) -> np.ndarray:
    """(n, 31) configurations of a slow walk along +x (0.9 m/s, 90 steps/min) at 20 fps."""
    return model_walk(model, n, x0, t0, FPS)


def _masks(model: BodyModel, cam, Q: np.ndarray) -> list[np.ndarray]:  # type: ignore[no-untyped-def]
    A, B, rA, rB = model.capsules(Q)
    a, b, ra, rb = project_capsules(cam, A, B, rA, rB)
    return [render_mask(a, b, ra, rb, cam.size, n=i) for i in range(Q.shape[0])]


def _lower_body_errors(est: FrameEstimate, truth_points: np.ndarray) -> tuple[float, float]:
    """Mean lower-body joint error with the true labels, and with the legs swapped."""
    P = np.array([est.points[n] for n in LOWER_BODY])
    true = float(np.linalg.norm(P - truth_points[LB], axis=1).mean())
    swapped = float(np.linalg.norm(P - truth_points[LB_SWAPPED], axis=1).mean())
    return true, swapped


@dataclass
class Tracked:
    truth: np.ndarray  # (F, 31), NaN rows where nobody is in view
    points: np.ndarray  # (F, 19, 3)
    estimates: list[FrameEstimate | None]


@pytest.fixture(scope="module")
def tracked() -> Tracked:
    """20 frames of walk, 2 empty frames, then the walker re-entering 0.6 m further on,
    tracked by the shipped `Tracker` (every stage and pass as `TrackerConfig()` has them).

    (Whole in view: a walker cut by the border is initialised only once seen
    whole, `test_initial_search_waits_for_a_whole_silhouette`.)
    """
    model = BodyModel(HEIGHT)
    cam = side_view()  # 640x480, lens distortion
    walk = _walk(model, WALK_FRAMES, x0=-0.6)
    back = _walk(model, REENTRY_FRAMES, x0=walk[-1, 0] + 0.6, t0=1.7)
    truth = np.vstack([walk, np.full((GAP_FRAMES, 31), np.nan), back])
    empty = np.zeros((cam.size[1], cam.size[0]), bool)
    masks = _masks(model, cam, walk) + [empty] * GAP_FRAMES + _masks(model, cam, back)
    result = Tracker().track(lambda: ([m] for m in masks), [cam], HEIGHT, FPS, seed=0)
    points = np.full((truth.shape[0], len(JOINTS), 3), np.nan)
    seen = ~np.isnan(truth[:, 0])
    points[seen] = model.points(truth[seen])
    return Tracked(truth, points, result.estimates)


def test_walk_is_tracked_within_the_side_view_target(tracked: Tracked) -> None:
    """Mean lower-body error over the 20 walking frames, the better of the two leg labellings,
    within the issue's side-view target of 0.07 m (the model's own body, no mismatch; every
    frame is the opening of a stretch, the tracker's hardest part)."""
    errs = [
        min(_lower_body_errors(est, tracked.points[i]))
        for i, est in enumerate(tracked.estimates[:WALK_FRAMES])
        if est is not None
    ]
    assert len(errs) == WALK_FRAMES
    assert np.mean(errs) < 0.07, np.round(errs, 3)
    # the body's root follows the walker along the walkway
    roots = np.array([est.dof[0] for est in tracked.estimates[:WALK_FRAMES]])  # type: ignore[union-attr]
    np.testing.assert_allclose(roots, tracked.truth[:WALK_FRAMES, 0], atol=0.12)
    ests = tracked.estimates[:WALK_FRAMES]
    assert all(0.0 < est.overlap <= 1.0 and est.weight > 0 for est in ests)  # type: ignore[union-attr]


def test_estimates_are_well_formed(tracked: Tracked) -> None:
    model = BodyModel(HEIGHT)  # the build changes girths, not the skeleton
    for est in tracked.estimates:
        if est is None:
            continue
        assert set(est.points) == set(JOINTS)
        assert est.dof.shape == (31,)
        assert np.all(est.dof >= model.lower) and np.all(est.dof <= model.upper)
        P = model.points(est.dof)[0]
        for i, name in enumerate(JOINTS):
            np.testing.assert_allclose(est.points[name], P[i])
        # grounded: the lowest foot point is on the floor
        feet = [JOINT_INDEX[n] for n in ("l_heel", "r_heel", "l_toe", "r_toe")]
        assert abs(P[feet, 2].min()) < 1e-6


def test_empty_masks_give_none_and_reentry_reinitialises(tracked: Tracked) -> None:
    est = tracked.estimates
    assert est[0] is not None and est[0].initialised
    assert all(e is not None and not e.initialised for e in est[1:WALK_FRAMES])
    assert est[WALK_FRAMES : WALK_FRAMES + GAP_FRAMES] == [None] * GAP_FRAMES
    first_back = est[WALK_FRAMES + GAP_FRAMES]
    assert first_back is not None and first_back.initialised
    assert all(e is not None and not e.initialised for e in est[WALK_FRAMES + GAP_FRAMES + 1 :])
    # found where the walker now is (0.6 m further on), not where they were lost
    for i in range(WALK_FRAMES + GAP_FRAMES, len(est)):
        e = est[i]
        assert e is not None
        assert abs(e.dof[0] - tracked.truth[i, 0]) < 0.12, (i, e.dof[0], tracked.truth[i, 0])
        assert min(_lower_body_errors(e, tracked.points[i])) < 0.25


def test_small_blob_is_nobody_and_bad_inputs_raise() -> None:
    cam = side_view()
    tracker = SequenceTracker([cam], HEIGHT, TrackerConfig(ipf=IPFConfig(M=3)))
    speck = np.zeros((480, 640), bool)
    speck[300:310, 300:310] = True  # 100 px < min_person_px
    assert tracker.step([speck]) is None
    assert tracker.lost
    with pytest.raises(ValueError, match="2 masks for 1 cameras"):
        tracker.step([speck, speck])
    with pytest.raises(ValueError, match="camera"):
        SequenceTracker([], HEIGHT)


def test_silhouette_columns_and_body_origin() -> None:
    model = BodyModel(HEIGHT)
    cams = two_views()
    q = model.neutral(0.25, 0.1, 0.0)
    masks = [_masks(model, c, q[None, :])[0] for c in cams]
    cols = silhouette_columns(masks + [np.zeros_like(masks[0])])
    assert cols[2] is None
    for col, mask in zip(cols[:2], masks, strict=True):
        ys, xs = np.nonzero(mask)
        assert col == pytest.approx(xs.mean())
    origin = body_origin(masks, cams)
    assert origin is not None and origin.shape == (2,)
    # the floor point under the lowest silhouette pixel: the near foot, within a foot of the root
    assert np.linalg.norm(origin - q[:2]) < 0.3
    assert body_origin([np.zeros_like(m) for m in masks], cams) is None


def _columns(cams, points: np.ndarray) -> list[float | None]:  # type: ignore[no-untyped-def]
    return [float(c.project(points)[0]) for c in cams]


def test_lateral_shift_two_cameras_recovers_the_displacement() -> None:
    rng = np.random.default_rng(61)
    cams = two_views()
    for _ in range(20):
        at = np.array([rng.uniform(-0.3, 0.3), rng.uniform(-0.2, 0.2), 0.9])
        s = rng.normal(0.0, 0.05, 2)
        moved = at + np.array([s[0], s[1], 0.0])
        got, unseen = lateral_shift(cams, _columns(cams, at), _columns(cams, moved), at)
        assert got.shape == (2,) and unseen is None
        # exact up to the linearisation (depth change, lens distortion): a few percent
        assert np.linalg.norm(got - s) < 0.1 * np.linalg.norm(s) + 1e-3, (s, got)


def test_lateral_shift_one_camera_gives_only_the_lateral_component() -> None:
    rng = np.random.default_rng(62)
    cam = side_view()  # looks along +y: its image x axis is world +x
    e = cam.R[0, :2] / np.linalg.norm(cam.R[0, :2])
    np.testing.assert_allclose(np.abs(e), [1.0, 0.0], atol=1e-9)
    for _ in range(10):
        at = np.array([rng.uniform(-0.5, 0.5), rng.uniform(-0.2, 0.2), 0.9])
        s = rng.normal(0.0, 0.05, 2)
        moved = at + np.array([s[0], s[1], 0.0])
        got, unseen = lateral_shift([cam], _columns([cam], at), _columns([cam], moved), at)
        assert unseen is not None and abs(float(np.dot(unseen, e))) < 1e-12
        lateral = float(np.dot(s, e))
        depth = float(s[0] * e[1] - s[1] * e[0])
        # nothing along the depth, which one view does not see
        assert abs(got[0] * e[1] - got[1] * e[0]) < 1e-12
        # the lateral component, up to the parallax of the depth move off the optical axis
        xc, _, zc = cam.to_camera(at)
        tol = 0.05 * abs(lateral) + abs(xc / zc * depth) + 1e-3
        assert abs(float(np.dot(got, e)) - lateral) < tol, (s, got)
    # a camera that lost the person contributes nothing
    none, unseen = lateral_shift([cam], [None], [320.0], np.array([0.0, 0.0, 0.9]))
    assert np.all(none == 0.0) and unseen is None


def test_lateral_shift_from_rendered_silhouettes() -> None:
    """The real use: the columns of the silhouettes of a body moved sideways, two views."""
    model = BodyModel(HEIGHT)
    cams = two_views()
    q0 = model.neutral(0.0, 0.0, 0.0)
    s = np.array([0.06, -0.04])
    q1 = q0.copy()
    q1[:2] += s
    before = silhouette_columns([_masks(model, c, q0[None, :])[0] for c in cams])
    after = silhouette_columns([_masks(model, c, q1[None, :])[0] for c in cams])
    got, _ = lateral_shift(cams, before, after, q0[:3])
    assert np.linalg.norm(got - s) < 0.01, got


def test_apparent_height_depth_finds_the_silhouettes_distance() -> None:
    """One view: the depth at which a body of known height spans the silhouette's rows."""
    model = BodyModel(HEIGHT)
    cam = side_view()  # at -y looking +y: depth is world +y
    q = model.ground(model.neutral(0.0, 0.0, 0.0)[None, :])[0]
    mask = _masks(model, cam, q[None, :])[0]
    rows = np.flatnonzero(mask.any(axis=1))
    drawn = (rows[-1] - rows[0] + 1) / cam.K[1, 1] * float(cam.depth(q[:3]))  # metres tall
    at = q[:3].copy()
    # at the right place, the right height asks for (almost) no move
    assert abs(apparent_height_depth(cam, mask, at, drawn)) < 0.04  # 1 % of 3.6 m (lens, tilt)
    # 0.3 m too near: move away by about 0.3 m; 0.3 m too far: come nearer
    near = at + [0.0, -0.3, 0.0]
    far = at + [0.0, 0.3, 0.0]
    assert apparent_height_depth(cam, mask, near, drawn) == pytest.approx(0.3, abs=0.05)
    assert apparent_height_depth(cam, mask, far, drawn) == pytest.approx(-0.3, abs=0.05)
    # a person cut by the image border tells nothing
    cut = mask.copy()
    cut[: rows[0] + 20] = False
    cut[0, :] = mask.any(axis=0)
    assert apparent_height_depth(cam, cut, at, drawn) is None


def test_tracker_reports_progress_of_each_pass() -> None:
    model = BodyModel(HEIGHT)
    cam = side_view()
    masks = _masks(model, cam, _walk(model, 3, x0=0.0))
    seen: list[tuple[str, int]] = []
    tracker = Tracker(TrackerConfig(ipf=IPFConfig(M=3), init_refine_iterations=2))
    result = tracker.track(
        lambda: ([m] for m in masks), [cam], HEIGHT, FPS, seed=1,
        progress=lambda name, done: seen.append((name, done)),
    )  # fmt: skip
    assert seen == [("levelling", 1), ("levelling", 2), ("levelling", 3)] + [
        ("tracking", 1), ("tracking", 2), ("tracking", 3)
    ]  # fmt: skip
    out = result.estimates
    assert len(out) == 3 and all(isinstance(e, FrameEstimate) for e in out)
    assert [e.initialised for e in out] == [True, False, False]  # type: ignore[union-attr]
    assert result.likelihoods > 0 and result.seconds["stage.ipf"] > 0


@pytest.mark.parametrize(
    ("path_end", "heading", "expected"),
    [
        ((1.0, 0.0), 55.0, -55.0),  # walking along +x, body turned 55 deg: back toward 0
        ((1.0, 0.0), 170.0, 10.0),  # walking backward along +x: toward 180, not 0
        ((-1.0, 0.0), -10.0, 10.0),  # walking along -x facing +x: backward, toward 0
        ((0.0, 1.0), 80.0, 10.0),
        ((0.1, 0.1), 40.0, None),  # 0.14 m: too short to tell
    ],
)
def test_travel_axis_offset(
    path_end: tuple[float, float], heading: float, expected: float | None
) -> None:
    path = np.linspace([0.0, 0.0], path_end, 10)
    off = travel_axis_offset(path, heading, 0.3)
    if expected is None:
        assert off is None
    else:
        assert off == pytest.approx(expected)


def test_travel_axis_offset_forward_only_turns_a_backward_model_round() -> None:
    path = np.linspace([0.0, 0.0], [1.0, 0.0], 10)  # walking along +x
    assert travel_axis_offset(path, 116.0, 0.3, backward=False) == pytest.approx(-116.0)
    assert travel_axis_offset(path, 116.0, 0.3) == pytest.approx(64.0)  # either way: to 180
    assert travel_axis_offset(path, -170.0, 0.3, backward=False) == pytest.approx(170.0)


def test_heading_far_off_the_travel_is_set_to_it_at_once() -> None:
    """A heading 100 degrees off jumps to the travel as soon as a short path shows it;
    20 degrees off is pulled a fraction of the way, once the full window is in."""
    tracker = SequenceTracker([side_view()], HEIGHT, TrackerConfig(), np.random.default_rng(0))
    cfg = tracker.config
    q = tracker.model.neutral(0.0, 0.0, 0.0)

    def turn(deg: float) -> float:
        q[3] = deg
        tracker.ipf.initialise(q[None, :], np.ones(1))
        frame = FrameState([], None, [], np.zeros(2), np.zeros(q.shape[0]))  # type: ignore[arg-type]
        heading(tracker, frame)
        return float(frame.shift[3])

    step = 0.06  # metres a frame along +x (1.2 m/s at 20 fps)
    tracker.path.extend([np.array([0.0, 0.0]), np.array([step, 0.0])])
    assert turn(100.0) == 0.0  # 0.06 m of path tells no direction yet
    for k in range(2, 4):
        tracker.path.append(np.array([k * step, 0.0]))
    assert turn(100.0) == pytest.approx(-100.0)  # 0.18 m: enough to snap
    assert turn(20.0) == 0.0  # not yet a full window for the pull
    for k in range(4, cfg.travel_window):
        tracker.path.append(np.array([k * step, 0.0]))
    assert turn(20.0) == pytest.approx(-cfg.heading_pull * 20.0)
    assert turn(-100.0) == pytest.approx(100.0)


def test_initial_search_waits_for_a_whole_silhouette() -> None:
    """A walker cut by the image border is not initialised on, unless no camera ever
    sees them whole (then after init_wait_frames frames)."""
    model = BodyModel(HEIGHT)
    cam = side_view()
    Q = _walk(model, 8, x0=1.25)  # at the right border: every mask touches it
    masks = _masks(model, cam, Q)
    assert all(mask_box(m)[2] >= cam.size[0] - 2 for m in masks)
    cfg = TrackerConfig(ipf=IPFConfig(M=3), refine_M=0, init_wait_frames=5)
    tracker = SequenceTracker([cam], HEIGHT, cfg, np.random.default_rng(0))
    out = [tracker.step([m]) for m in masks]
    assert out[:5] == [None] * 5
    assert out[5] is not None and out[5].initialised
    assert all(e is not None and not e.initialised for e in out[6:])
