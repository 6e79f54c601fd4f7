"""hindsight.track_frames: each stretch's opening re-tracked backwards by the settled tracker."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pytest

from gaitwatch.synth.scene_setups import side_view
from gaitwatch.tracker import FrameEstimate, TrackerConfig
from gaitwatch.tracker.body_model import DOF_INDEX, BodyModel
from gaitwatch.tracker.hindsight import HeldFrame, agree, blend, track_frames
from gaitwatch.tracker.ipf import IPFConfig
from gaitwatch.tracker.joints import JOINT_INDEX, JOINTS, LOWER_BODY, mirror_name
from gaitwatch.tracker.likelihood import FrameObservation
from gaitwatch.tracker.pipeline import SequenceTracker
from gaitwatch.tracker.render import project_capsules, render_mask
from tests.utils.model_walk import model_walk

D = DOF_INDEX
HEIGHT = 1.72
FPS = 20.0
WINDOW = 8
WALK = 14  # frames of the first stretch: longer than the window
GAP = 2  # empty frames: the person is lost
REENTRY = 5  # frames of the second stretch: shorter than the window
CONFIG = TrackerConfig(ipf=IPFConfig(M=27), retrack_frames=WINDOW)


def _walk(model: BodyModel, n: int, x0: float, t0: float) -> np.ndarray:
    return model_walk(model, n, x0, t0, FPS)


@dataclass
class Runs:
    frames: list[list[np.ndarray] | None]
    truth: np.ndarray  # (F, 19, 3), NaN where nobody is in view
    forward: list[FrameEstimate | None]
    forward_likelihoods: list[int]  # the forward tracker's count after each frame
    hindsight: list[FrameEstimate | None]
    hindsight_likelihoods: int


@pytest.fixture(scope="module")
def runs() -> Runs:
    """A walk, two empty frames, an unreadable frame, a short re-entry; tracked both ways."""
    model = BodyModel(HEIGHT)
    cam = side_view()
    first = _walk(model, WALK, -0.7, 0.0)
    second = _walk(model, REENTRY, first[-1, 0] + 0.5, 1.3)
    Q = np.vstack([first, second])
    A, B, rA, rB = model.capsules(Q)
    a, b, ra, rb = project_capsules(cam, A, B, rA, rB)
    masks = [[render_mask(a, b, ra, rb, cam.size, n=i)] for i in range(Q.shape[0])]
    empty = [np.zeros((cam.size[1], cam.size[0]), bool)]
    frames: list[list[np.ndarray] | None] = masks[:WALK] + [empty] * GAP + masks[WALK:]
    frames.insert(5, None)  # a frame that could not be decoded, inside the first window
    nan = np.full((1, len(JOINT_INDEX), 3), np.nan)
    P = model.points(Q)
    truth = np.concatenate([P[:5], nan, P[5:WALK], np.repeat(nan, GAP, 0), P[WALK:]])

    forward_tracker = SequenceTracker(
        [cam], HEIGHT, replace(CONFIG, retrack_frames=0), np.random.default_rng(3)
    )
    forward, counts = [], []
    for m in frames:
        forward.append(forward_tracker.step(m) if m is not None else None)
        counts.append(forward_tracker.likelihood_evaluations)
    tracker = SequenceTracker([cam], HEIGHT, CONFIG, np.random.default_rng(3))
    hindsight = list(track_frames(tracker, frames))
    return Runs(
        frames,
        truth,
        forward,
        counts,
        hindsight,
        tracker.likelihood_evaluations,
    )


def _error(est: FrameEstimate, truth: np.ndarray) -> float:
    """Lower-body error with the better of the two leg labellings (a side view)."""
    P = np.array([est.points[n] for n in LOWER_BODY])
    true = [JOINT_INDEX[n] for n in LOWER_BODY]
    swapped = [JOINT_INDEX[mirror_name(n)] for n in LOWER_BODY]
    return min(float(np.linalg.norm(P - truth[idx], axis=1).mean()) for idx in (true, swapped))


def test_one_estimate_per_frame_and_none_where_nobody_or_no_frame(runs: Runs) -> None:
    assert len(runs.hindsight) == len(runs.frames)
    for frame, truth, est in zip(runs.frames, runs.truth, runs.hindsight, strict=True):
        assert (est is None) == (frame is None or np.isnan(truth[0, 0]))
    initialised = [i for i, e in enumerate(runs.hindsight) if e is not None and e.initialised]
    assert initialised == [0, WALK + 1 + GAP]  # each stretch's first frame keeps its flag


def test_frames_after_the_window_are_the_forward_tracker_s(runs: Runs) -> None:
    """The backward pass runs on a copy: the forward tracking goes on exactly as without it."""
    # frames 0..WINDOW-1 (one unreadable) are the window; WINDOW is the one re-tracked from
    for i in range(WINDOW, WALK + 1):
        np.testing.assert_array_equal(runs.hindsight[i].dof, runs.forward[i].dof)  # type: ignore[union-attr]
    opening = [i for i in range(WINDOW) if runs.forward[i] is not None]
    changed = [
        i for i in opening
        if not np.array_equal(runs.hindsight[i].dof, runs.forward[i].dof)  # type: ignore[union-attr]
    ]  # fmt: skip
    assert changed == opening


def test_a_stretch_lost_before_its_window_fills_is_retracked_from_its_last_frame(
    runs: Runs,
) -> None:
    start = WALK + 1 + GAP
    last = len(runs.frames) - 1
    for i in range(start, last):
        assert not np.array_equal(runs.hindsight[i].dof, runs.forward[i].dof)  # type: ignore[union-attr]
    np.testing.assert_array_equal(runs.hindsight[last].dof, runs.forward[last].dof)  # type: ignore[union-attr]


def test_the_backward_pass_is_counted_in_the_likelihoods(runs: Runs) -> None:
    """Each re-tracked frame costs what a forward frame after the initial search costs."""
    retracked = (WINDOW - 1) + (REENTRY - 1)  # tracked frames before each stretch's last one
    per_frame = np.diff(runs.forward_likelihoods)[1:WINDOW]  # frames 1..WINDOW-1 (one unread)
    frame_cost = float(np.max(per_frame))
    extra = runs.hindsight_likelihoods - runs.forward_likelihoods[-1]
    assert abs(extra - retracked * frame_cost) <= 0.1 * retracked * frame_cost, (extra, frame_cost)


def test_the_opening_is_tracked_no_worse_than_forward(runs: Runs) -> None:
    """The re-tracked frames of the first stretch, against the forward pass's."""
    opening = [i for i in range(WINDOW) if runs.forward[i] is not None]
    forward = np.mean([_error(runs.forward[i], runs.truth[i]) for i in opening])  # type: ignore[arg-type]
    hindsight = np.mean([_error(runs.hindsight[i], runs.truth[i]) for i in opening])  # type: ignore[arg-type]
    assert hindsight <= forward + 0.01, (hindsight, forward)


def _estimate(model: BodyModel, q: np.ndarray) -> FrameEstimate:
    P = model.points(q[None, :])[0]
    return FrameEstimate({n: P[i] for i, n in enumerate(JOINTS)}, q, weight=0.0, overlap=0.0)


def test_estimates_agree_only_with_every_lower_body_joint_close() -> None:
    model = BodyModel(HEIGHT)
    q = model.ground(model.neutral(0.0, 3.0, 0.0)[None, :])[0]
    a = _estimate(model, q)
    near = _estimate(model, q + np.eye(31)[0] * 0.09)  # the whole body 9 cm along x
    far = _estimate(model, q + np.eye(31)[0] * 0.11)
    assert agree(a, near) and not agree(a, far)
    knee = q.copy()
    knee[D["r_knee_flexion"]] += 25.0  # one ankle moves ~0.2 m, the rest stays
    assert not agree(a, _estimate(model, knee))


def test_blend_takes_the_mean_pose_and_weighs_it_on_the_frame() -> None:
    """A knee caught 6 degrees late forwards and 6 early backwards: the mean is the true pose."""
    cam = side_view()
    tracker = SequenceTracker([cam], HEIGHT, CONFIG)
    model = tracker.model
    q = _walk(model, 1, 0.0, 0.3)[0]
    q[3] = 179.0  # facing -x: the two headings below straddle the wrap
    q = model.ground(q[None, :])[0]
    A, B, rA, rB = model.capsules(q[None, :])
    mask = render_mask(*project_capsules(cam, A, B, rA, rB), cam.size)
    late, early = q.copy(), q.copy()
    late[D["l_knee_flexion"]] -= 6.0
    early[D["l_knee_flexion"]] += 6.0
    late[3], early[3] = 177.0, -179.0  # 178 the short way round, not -1
    est = blend(tracker, [mask], _estimate(model, late), _estimate(model, early))
    assert est.dof[D["l_knee_flexion"]] == pytest.approx(q[D["l_knee_flexion"]])
    assert est.dof[3] == pytest.approx(179.0)
    lowest = min(est.points[n][2] for n in ("l_heel", "r_heel", "l_toe", "r_toe"))
    assert lowest == pytest.approx(0.0, abs=1e-9)  # grounded anew
    obs = FrameObservation.from_masks([mask], [cam], CONFIG.target_px)
    w_late, w_early = obs.weights(model, np.stack([late, early]))
    assert est.weight > max(w_late, w_early)
    assert 0.0 < est.overlap <= 1.0 and not est.initialised


def test_held_frames_give_back_their_masks_bit_for_bit() -> None:
    rng = np.random.default_rng(0)
    masks = [rng.random((5, 7)) > 0.5, rng.random((3, 11)) > 0.3]  # sizes not multiples of 8
    held = HeldFrame.hold(masks, None)
    assert sum(b.nbytes for b in held.packed) == 5 + 5  # type: ignore[union-attr]
    back = held.masks()
    assert back is not None and len(back) == 2
    for a, b in zip(masks, back, strict=True):
        assert b.dtype == bool
        np.testing.assert_array_equal(a, b)
    assert HeldFrame.hold(None, None).masks() is None


def test_backward_copy_is_independent_and_resumes_a_lost_tracker() -> None:
    cam = side_view()
    tracker = SequenceTracker([cam], HEIGHT, CONFIG, np.random.default_rng(0))
    model = tracker.model
    Q = _walk(model, 3, 0.0, 0.0)
    A, B, rA, rB = model.capsules(Q)
    a, b, ra, rb = project_capsules(cam, A, B, rA, rB)
    masks = [[render_mask(a, b, ra, rb, cam.size, n=i)] for i in range(3)]
    for m in masks[:2]:
        tracker.step(m)
    tracker.step([np.zeros((cam.size[1], cam.size[0]), bool)])  # the person is lost
    assert tracker.lost
    back = tracker.backward_copy()
    assert not back.lost and back.config.heading_pull == 0.0
    assert tracker.config.heading_pull == CONFIG.heading_pull
    before = tracker.ipf.estimate.copy()
    est = back.step(masks[0])
    assert est is not None and not est.initialised  # tracked on, not searched anew
    np.testing.assert_array_equal(tracker.ipf.estimate, before)
    assert tracker.lost
