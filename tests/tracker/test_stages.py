"""The per-frame stages: their order is data, and the depth cue reads a stooped pose's height."""

from __future__ import annotations

import numpy as np
import pytest

from gaitwatch.synth.scene_setups import side_view
from gaitwatch.tracker import TrackerConfig
from gaitwatch.tracker.body_model import DOF_INDEX
from gaitwatch.tracker.pipeline import SequenceTracker
from gaitwatch.tracker.stages import STAGES, pose_height_ratio


def _tracker_at(trunk_flexion_deg: float, **config: object) -> SequenceTracker:
    tracker = SequenceTracker(
        [side_view()], 1.70, TrackerConfig(**config), np.random.default_rng(0)
    )  # type: ignore[arg-type]
    q = tracker.model.neutral(0.0, 0.0, 0.0)
    q[DOF_INDEX["trunk_flexion"]] = trunk_flexion_deg
    tracker.ipf.initialise(tracker.model.ground(q[None, :]), np.ones(1))
    return tracker


def test_a_stooped_pose_stands_shorter_than_the_stated_height() -> None:
    assert pose_height_ratio(_tracker_at(0.0, depth_pose_height=True)) == pytest.approx(1.0)
    stooped = pose_height_ratio(_tracker_at(25.0, depth_pose_height=True))
    # the head comes down with the trunk: by 1 - cos(25 deg) of the trunk-to-head length
    assert 0.93 < stooped < 0.98
    assert pose_height_ratio(_tracker_at(25.0, depth_pose_height=False)) == 1.0


def test_the_stage_order_is_configuration_and_refuses_unknown_stages() -> None:
    assert set(TrackerConfig().stages) == set(STAGES)
    with pytest.raises(ValueError, match="unknown stage"):
        TrackerConfig(stages=("ipf", "moonwalk"))
    with pytest.raises(ValueError, match="'ipf'"):
        TrackerConfig(stages=("recentre", "refine"))
    with pytest.raises(ValueError, match="depth_along_heading"):
        TrackerConfig(depth_along_heading="yes")
    paper = TrackerConfig(stages=("ipf",))
    assert [paper.enabled(s) for s in STAGES] == [s == "ipf" for s in STAGES]


def test_a_leap_of_the_root_ends_the_bout() -> None:
    """A walk at 1.2 m/s, then the estimate 1.5 m off for the rest: two runs, not one."""
    from gaitwatch.tracker.joints import JOINTS
    from gaitwatch.tracker.tracker import BOUT_MIN_S, measure_bouts

    fps, n = 20.0, 80
    x = 1.2 * np.arange(n) / fps
    y = np.where(np.arange(n) < 50, 0.0, 1.5)
    sacrum = np.stack([x, y, np.full(n, 0.9)], axis=1)
    points = {name: sacrum.copy() for name in JOINTS}
    bouts = measure_bouts(points, np.ones(n), fps)
    assert [(b.first, b.last) for b in bouts] == [(0, 49), (50, 79)]
    # the same walk without the leap is one bout; cut shorter than BOUT_MIN_S, none
    points = {name: np.stack([x, np.zeros(n), np.full(n, 0.9)], axis=1) for name in JOINTS}
    assert [(b.first, b.last) for b in measure_bouts(points, np.ones(n), fps)] == [(0, 79)]
    short = int(BOUT_MIN_S * fps) - 1
    assert measure_bouts({k: v[:short] for k, v in points.items()}, np.ones(short), fps) == []


def test_a_person_lost_for_a_moment_is_found_again_at_their_depth() -> None:
    """Side view: three empty frames, then a silhouette that lost its feet (a real clip's
    fragment), whose floor point lies metres off: the search starts at the last depth
    (`pytest tests/tracker/test_stages.py -k lost`)."""
    from gaitwatch.synth.accuracy import lower_body_error
    from gaitwatch.tracker import Tracker
    from gaitwatch.tracker.body_model import BodyModel
    from gaitwatch.tracker.joints import JOINTS
    from gaitwatch.tracker.likelihood import mask_box
    from gaitwatch.tracker.render import project_capsules, render_mask
    from tests.utils.model_walk import model_walk

    model, cam = BodyModel(1.72), side_view()
    walk = model_walk(model, 34, x0=-1.0)
    masks = [
        render_mask(*project_capsules(cam, *model.capsules(q[None, :])), cam.size) for q in walk
    ]
    footless = masks[23].copy()
    _, y0, _, y1 = mask_box(footless)
    footless[y0 + int(0.7 * (y1 - y0)) :] = False  # below the knees: gone
    frames = masks[:20] + [np.zeros_like(masks[0])] * 3 + [footless] + masks[24:]

    def track(config: TrackerConfig, seed: int) -> tuple[np.ndarray, float]:
        result = Tracker(config).track(lambda: ([m] for m in frames), [cam], 1.72, 20.0, seed=seed)
        assert result.estimates[23] is not None and result.estimates[23].initialised
        depth = np.array([e.dof[1] for e in result.estimates[23:]])  # type: ignore[union-attr]
        P = model.points(walk[23:])
        est = {n: np.array([e.points[n] for e in result.estimates[23:]]) for n in JOINTS}  # type: ignore[union-attr]
        truth = {n: P[:, i] for i, n in enumerate(JOINTS)}
        return np.abs(depth - walk[23:, 1]), float(
            np.mean(lower_body_error(est, truth, allow_swap=True))
        )

    # measured, seeds 0 / 1 / 2: 0.028 / 0.039 / 0.038 m of depth at worst, lower-body error
    # 0.10 / 0.23 / 0.17 m over the 11 frames (legs found from a knee-less silhouette stay
    # wrong for some frames; one seed alone once held 0.12 m). Searched for at the footless
    # floor point (reinit_memory_frames=0, init_depth_disagree_m=100) the model stood 1.6-2.1
    # m off, 1.8 m of error: the depth is what this guards.
    for seed in (0, 1, 2):
        depth_off, error = track(TrackerConfig(), seed)
        assert depth_off.max() < 0.15 and error < 0.3, (seed, depth_off.max(), error)


def test_a_start_metres_off_in_depth_is_corrected_where_the_cue_agrees() -> None:
    """Side view: the estimate put 2 m too far after the first frame (a real clip's walker
    entered half seen and was placed 2.4 m off, Sports2D). The height cue agrees frame
    after frame, so the depth goes where it says; held to ``depth_step_max_m`` a frame
    (``depth_cue_agree_m=0``) it is still over half a metre off after 20 frames
    (`pytest tests/tracker/test_stages.py -k metres_off`)."""
    from gaitwatch.tracker.body_model import BodyModel
    from gaitwatch.tracker.render import project_capsules, render_mask
    from tests.utils.model_walk import model_walk

    model, cam = BodyModel(1.72), side_view()
    walk = model_walk(model, 22, x0=-1.0)
    masks = [
        render_mask(*project_capsules(cam, *model.capsules(q[None, :])), cam.size) for q in walk
    ]

    def depth_off(config: TrackerConfig) -> float:
        tracker = SequenceTracker([cam], 1.72, config, np.random.default_rng(0))
        tracker.step([masks[0]])
        tracker.ipf.particles[:, 1] += 2.0  # the side view's depth is the world's y
        for m in masks[1:]:
            est = tracker.step([m])
        assert est is not None
        return abs(float(est.dof[1] - walk[-1, 1]))

    assert depth_off(TrackerConfig()) < 0.25
    assert depth_off(TrackerConfig(depth_cue_agree_m=0.0)) > 0.5


def test_a_silhouette_that_lost_its_top_leaves_the_depth_where_it_was() -> None:
    """Side view: from the eighth frame on the silhouette loses its upper third (a grey shirt
    against a grey wall, seed 8's thin walker), so the apparent height reads the walker far
    away while the floor point under the feet stays put. Where the two cues disagree by more
    than ``depth_cues_disagree_m`` the root moves only as far as both agree, and the depth
    holds; the height cue alone walks the model off (`pytest tests/tracker/test_stages.py -k
    lost_its_top`)."""
    from gaitwatch.tracker.body_model import BodyModel
    from gaitwatch.tracker.likelihood import mask_box
    from gaitwatch.tracker.render import project_capsules, render_mask
    from tests.utils.model_walk import model_walk

    model, cam = BodyModel(1.72), side_view()
    walk = model_walk(model, 30, x0=-1.0)
    masks = []
    for k, q in enumerate(walk):
        mask = render_mask(*project_capsules(cam, *model.capsules(q[None, :])), cam.size)
        if k >= 8:
            _, y0, _, y1 = mask_box(mask)
            mask[: y0 + int(0.35 * (y1 - y0))] = False
        masks.append(mask)

    def depth_off(config: TrackerConfig) -> float:
        tracker = SequenceTracker([cam], 1.72, config, np.random.default_rng(0))
        off = []
        for m, q in zip(masks, walk, strict=True):
            est = tracker.step([m])
            assert est is not None
            off.append(abs(float(est.dof[1] - q[1])))  # the side view's depth is the world's y
        return max(off)

    assert depth_off(TrackerConfig()) < 0.2
    assert depth_off(TrackerConfig(depth_cues_disagree_m=None)) > 0.5


def test_a_body_cut_by_the_images_side_is_tracked_but_times_no_step() -> None:
    """`cut_at_side`: every camera that sees the person sees its silhouette reach the left or
    right edge (walking out of view); those frames are NaN in the gait's trajectories."""
    from gaitwatch.tracker.config import FrameEstimate
    from gaitwatch.tracker.geometry import cut_at_side, whole_views
    from gaitwatch.tracker.joints import JOINTS
    from gaitwatch.tracker.tracker import TrackResult

    cam = side_view((320, 240))
    inside, at_left, at_bottom = (np.zeros((240, 320), bool) for _ in range(3))
    inside[40:200, 100:140] = True
    at_left[40:200, 0:30] = True
    at_bottom[100:240, 100:140] = True
    assert cut_at_side([at_left], [cam]) and not cut_at_side([at_bottom], [cam])
    assert not cut_at_side([inside], [cam]) and not cut_at_side([np.zeros_like(inside)], [cam])
    assert not cut_at_side([at_left, inside], [cam, cam])  # the other camera sees it whole
    # ...but only the other camera counts as seeing the person whole; a foot cut off at the
    # bottom is not out of the camera's sight sideways
    assert whole_views([at_left, inside], [cam, cam], 10) == 1
    assert whole_views([at_bottom, inside, np.zeros_like(inside)], [cam] * 3, 10) == 2
    est = [
        FrameEstimate({n: np.zeros(3) for n in JOINTS}, np.zeros(31), 0.5, 0.5, cut_at_side=c)
        for c in (False, True, False)
    ]
    result = TrackResult(est, [cam], None, None, 20.0)  # type: ignore[arg-type]
    points, weights = result.trajectories()
    assert np.isnan(points["sacrum"][1]).all() and np.isfinite(points["sacrum"][[0, 2]]).all()
    assert weights.tolist() == [0.5, 0.0, 0.5]


def test_a_sideways_move_is_carried_along_the_heading_into_depth() -> None:
    from gaitwatch.tracker.stages import along_heading

    unseen = np.array([0.0, 1.0])  # a camera looking along +y sees x sideways
    move = along_heading(np.array([0.05, 0.0]), unseen, 45.0)
    np.testing.assert_allclose(move, [0.0, 0.05], atol=1e-12)  # as far in depth as across
    np.testing.assert_allclose(along_heading(np.array([0.05, 0.0]), unseen, 0.0), 0.0, atol=1e-12)
    # walking nearly at the camera, the sideways move says nothing of the depth
    assert not along_heading(np.array([0.01, 0.0]), unseen, 75.0).any()


def test_a_walker_one_of_two_cameras_sees_alone_is_kept_up_with_obliquely() -> None:
    """At the far end of a room only one of two corner cameras sees the walker, at 45
    degrees: its sideways view shows only part of each step, and the depth cue pulled at
    the lone camera's 0.3 a frame lagged behind the walker (root 0.069-0.095 m off after the
    first 10 frames, seeds 0-2); carried along the heading, 0.056-0.068 m; taken whole
    (``depth_gain_several = 1.0``, shipped), 0.039-0.040 m (`pytest
    tests/tracker/test_stages.py -k obliquely`, the rng's seed set to 0, 1, 2)."""
    from gaitwatch.synth.scene_setups import two_views
    from gaitwatch.tracker.body_model import BodyModel
    from gaitwatch.tracker.render import project_capsules, render_mask
    from tests.utils.model_walk import model_walk

    model, cams = BodyModel(1.72), two_views()
    walk = model_walk(model, 40, x0=-1.6, speed_mps=1.2, cadence_spm=105.0)
    seen = [
        render_mask(*project_capsules(cams[0], *model.capsules(q[None, :])), cams[0].size)
        for q in walk
    ]
    unseen = np.zeros_like(seen[0])  # the other camera's view is empty: the person is not in it

    def root_error(config: TrackerConfig) -> float:
        tracker = SequenceTracker(cams, 1.72, config, np.random.default_rng(0))
        errors = []
        for i, m in enumerate(seen):
            est = tracker.step([m, unseen])
            assert est is not None
            if i >= 10:  # once the heading has settled
                errors.append(float(np.hypot(*(est.dof[:2] - walk[i, :2]))))
        return float(np.mean(errors))

    assert root_error(TrackerConfig()) < 0.05
