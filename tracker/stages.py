"""The per-frame stages that `SequenceTracker` runs on a tracked frame, in `TrackerConfig.stages`
order.

The paper's method is one stage, ``ipf``: selection, the I-grid with white
noise, and the measure. Every other stage is an addition with one job; each
is switched by its `TrackerConfig` field, and ``docs/tracker-decisions.md``
says what it fixed and which harness command measured it (``scripts/evaluate.py``).

Stages before ``ipf`` build the prediction's input (`FrameState.shift`, the
damped axis); stages after it propose candidate configurations that are
weighed and merged into the particle set, so the next frame's selection
chooses among them too. None of them is a motion model: each reads only the
current frame's silhouettes and the filter's state.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from gaitwatch.tracker.body_model import DOF_INDEX
from gaitwatch.tracker.geometry import (
    apparent_height_depth,
    floor_direction,
    lateral_shift,
    travel_axis_offset,
)
from gaitwatch.tracker.ipf import ankle_search, leg_search, legs_exchanged
from gaitwatch.tracker.joints import JOINT_INDEX
from gaitwatch.tracker.likelihood import FrameObservation

if TYPE_CHECKING:
    from gaitwatch.tracker.config import TrackerConfig
    from gaitwatch.tracker.pipeline import SequenceTracker


@dataclass
class FrameState:
    """What the stages of one frame share: its silhouettes and the prediction being built."""

    masks: list[NDArray[np.bool_]]
    obs: FrameObservation
    columns: list[float | None]
    origin: NDArray[np.float64]
    shift: NDArray[np.float64]  # (31,) added to every selected particle before the grid
    unseen: NDArray[np.float64] | None = None  # the floor direction no camera sees sideways
    lateral: NDArray[np.float64] | None = None  # the root's sideways move (`recentre`)


Stage = Callable[["SequenceTracker", FrameState], None]
HEAD = JOINT_INDEX["head"]
TRUNK_LEAN = [DOF_INDEX[n] for n in ("pelvis_tilt", "trunk_flexion", "neck_flexion")]


def recentre(tracker: SequenceTracker, frame: FrameState) -> None:
    """Move the root by the silhouettes' sideways motion since the last frame (a measurement)."""
    if tracker.previous_columns is None:
        return
    root = tracker.ipf.estimate[:3]
    frame.lateral, frame.unseen = lateral_shift(
        tracker.cameras, tracker.previous_columns, frame.columns, root
    )
    frame.shift[:2] += frame.lateral


#: The heading must be within this cosine of the seen (sideways) direction for the
#: sideways move to say how far the walker went in depth (60 degrees).
ALONG_HEADING_MIN_COS = 0.5


def along_heading(
    lateral: NDArray[np.float64], unseen: NDArray[np.float64], heading_deg: float
) -> NDArray[np.float64]:
    """The depth move (2,) that puts a sideways move ``lateral`` (2,) on the heading's line.

    ``unseen`` is the unit floor direction no camera sees sideways; the seen one is
    perpendicular to it. Zero when the heading is within 60 degrees of ``unseen``
    (walking at or away from the camera, the sideways move says little).
    """
    h = np.array([np.cos(np.radians(heading_deg)), np.sin(np.radians(heading_deg))])
    seen = np.array([-unseen[1], unseen[0]])
    across = float(np.dot(seen, h))
    if abs(across) < ALONG_HEADING_MIN_COS:
        return np.zeros(2)
    return float(np.dot(seen, lateral)) / across * float(np.dot(unseen, h)) * unseen


def depth_cue(tracker: SequenceTracker, frame: FrameState) -> None:
    """One view: pull the unseen depth toward where the person's apparent height puts it.

    The floor point under the silhouette (cue "floor") is exact with a good
    calibration but half a degree of tilt error moves it decimetres at a
    grazing view; the apparent height (cue "height") hardly depends on tilt
    but carries the stated height's error. The cues given are averaged.

    With a lone camera the depth they give is a median over the last
    ``depth_cue_frames`` frames and the root moves at most ``depth_step_max_m``
    a frame: a silhouette that lost its legs for a frame or two (a real clip's
    fragments) reads metres off, and a walker's depth changes little from frame
    to frame. Where those cues agree within ``depth_cue_agree_m`` the root goes
    where they say: Sports2D's walker, placed 2.4 m too far when she entered half
    seen, was walked back at 5 cm a frame over 40 frames and her walk read as turns.
    With several cameras the others fix the depth again as soon as they see, so a
    frame one camera sees alone takes its cue as it is, and whole (``depth_gain_several``):
    pulled 0.3 of the way a frame, the root lagged 0.069-0.095 m behind a walker only one of
    two corner cameras sees, at 45 degrees, and 0.039-0.040 m taken whole (`pytest
    tests/tracker/test_stages.py -k obliquely`); the harness's two views' speed errors went
    from 0.057 to 0.027 m/s on seeds 8 and 9 (docs/tracker-decisions.md, round 10).

    A smoothed cue lags a walker whose depth changes. With ``depth_along_heading`` the sideways
    move is also carried along the heading into depth (a person walks where they
    face), but only where the cue's own trend over its last ``DEPTH_TREND_FRAMES``
    frames confirms that much motion in depth: a heading 37 degrees off the walk
    (sarwesh's first frames) would otherwise drift the root, and the heading, which
    follows the root's path, with it. Off by default: for a lone camera ("always")
    Sports2D's wandering heading still got through, and for one of several
    ("several") the harness's two views were no better (docs/tracker-decisions.md).
    """
    if frame.unseen is None:
        return
    cfg = tracker.config
    root = tracker.ipf.estimate[:3]
    lone = len(tracker.cameras) == 1
    height = cfg.apparent_height * tracker.model.height_m * pose_height_ratio(tracker)
    near = tracker.model.shape.hip_half_width  # the feet are under the hips
    moves = []
    for k, (cam, mask) in enumerate(zip(tracker.cameras, frame.masks, strict=True)):
        direction = floor_direction(cam)
        if direction is None or not mask.any():
            continue
        axis = direction[0]
        floor = float(np.dot(frame.origin - root[:2], axis))
        cues = []
        if "floor" in cfg.depth_cues:
            cues.append(floor)
        d = apparent_height_depth(cam, mask, root, height, near)
        if "height" in cfg.depth_cues and d is not None:
            cues.append(d)
        if not cues:
            continue
        cue = float(np.mean(cues))
        if d is not None and cues_disagree(d, floor, cfg.depth_cues_disagree_m):
            cue = float(np.clip(0.0, min(d, floor), max(d, floor)))
        here = float(np.dot(root[:2], axis))
        seen = tracker.depth_seen.setdefault(k, deque(maxlen=cfg.depth_cue_frames if lone else 1))
        seen.append(here + cue)
        trend = tracker.depth_trend.setdefault(k, deque(maxlen=DEPTH_TREND_FRAMES))
        trend.append(seen[-1])
        move = float(np.median(seen)) - here
        moves.append(move * axis)
    if moves:
        gain = cfg.depth_gain if lone else cfg.depth_gain_several
        step = gain * np.mean(moves, axis=0)
        length = float(np.hypot(step[0], step[1]))
        if lone and length > cfg.depth_step_max_m and not _cue_agrees(tracker, cfg):
            step *= cfg.depth_step_max_m / length
        frame.shift[:2] += step
    along = cfg.depth_along_heading == "always" or (
        cfg.depth_along_heading == "several" and not lone
    )
    if along and frame.lateral is not None and len(moves) == 1:
        frame.shift[:2] += _confirmed_along_heading(tracker, frame)


def cues_disagree(height_cue: float, floor_cue: float, limit_m: float | None) -> bool:
    """Whether the apparent height and the floor point under the silhouette disagree by more
    than a calibration's error explains (``limit_m``; None: never).

    Then one end of the silhouette is missing or added (a shirt the wall's colour, lost feet,
    raised arms, a shadow) and the frame moves the root only as far as both cues agree: not
    at all when they point opposite ways. A thin walker's grey shirt vanished against a grey
    wall for 24 frames and the height cue alone put her 1.8 m too far (seed 8,
    ``docs/tracker-decisions.md``).
    """
    return limit_m is not None and abs(height_cue - floor_cue) > limit_m


#: Frames over which the depth cue's trend must confirm a move carried along the heading.
DEPTH_TREND_FRAMES = 10
#: The most the heading may be off the root's travel for a move to be carried along it.
ALONG_HEADING_TRAVEL_DEG = 20.0


def _confirmed_along_heading(tracker: SequenceTracker, frame: FrameState) -> NDArray[np.float64]:
    """The sideways move carried along the heading into depth, where the heading is within
    ``ALONG_HEADING_TRAVEL_DEG`` of the root's travel over the last ``travel_window`` frames
    and the one seeing camera's cue trend (metres a frame along its ray, a least-squares
    slope) goes the same way and at least half as fast; otherwise nothing. Sports2D's
    tracked heading wandered 30-90 degrees off her walk, which the trend alone let through
    on 26 frames (cadence 98.3 -> 107.2 steps/min against MediaPipe's 96.9)."""
    assert frame.lateral is not None and frame.unseen is not None
    heading = float(tracker.ipf.estimate[3])
    cfg = tracker.config
    if len(tracker.path) < tracker.path.maxlen:
        return np.zeros(2)
    off = travel_axis_offset(
        np.array(tracker.path), heading, cfg.travel_min_m, backward=cfg.walk_backward
    )
    if off is None or abs(off) > ALONG_HEADING_TRAVEL_DEG:
        return np.zeros(2)
    move = along_heading(frame.lateral, frame.unseen, heading)
    if not move.any():
        return move
    k = next(k for k, mask in enumerate(frame.masks) if mask.any() and k in tracker.depth_trend)
    trend = tracker.depth_trend[k]
    if len(trend) < DEPTH_TREND_FRAMES:
        return np.zeros(2)
    direction = floor_direction(tracker.cameras[k])
    assert direction is not None  # the cue was taken along it
    slope = float(np.polyfit(np.arange(len(trend)), np.asarray(trend), 1)[0])
    along = float(np.dot(move, direction[0]))
    if along * slope <= 0 or abs(slope) < 0.5 * abs(along):
        return np.zeros(2)
    return move


def _cue_agrees(tracker: SequenceTracker, cfg: TrackerConfig) -> bool:
    """Whether a lone camera's last ``depth_cue_frames`` cues agree within ``depth_cue_agree_m``:
    then the depth is where they say (a start 3 m off is not walked back at 5 cm a frame), and
    only a cue that jumps about (fragments) is held to ``depth_step_max_m``."""
    seen = tracker.depth_seen.get(0)
    if seen is None or len(seen) < cfg.depth_cue_frames:
        return False
    return max(seen) - min(seen) <= cfg.depth_cue_agree_m


def pose_height_ratio(tracker: SequenceTracker) -> float:
    """How tall the estimate's pose stands against the model standing upright (1.0 when
    ``depth_pose_height`` is off): a stooped walker's silhouette is shorter than their
    stated height, and read as upright it would put them too far away."""
    if not tracker.config.depth_pose_height:
        return 1.0
    model = tracker.model
    q = tracker.ipf.estimate
    upright = q.copy()  # the same legs, so only the trunk's and neck's lean counts
    upright[TRUNK_LEAN] = 0.0
    now, standing = model.points(model.ground(np.stack([q, upright])))[:, HEAD, 2]
    return float(np.clip(now / standing, 0.7, 1.0)) if standing > 0 else 1.0


def heading(tracker: SequenceTracker, frame: FrameState) -> None:
    """Turn the heading toward the axis of travel of the root's recent path.

    Within ``heading_snap_deg`` of it, a fraction ``heading_pull`` of the way
    once the path spans ``travel_window`` frames; further off, the whole way
    as soon as a shorter path shows the travel.
    """
    cfg = tracker.config
    if len(tracker.path) < 2:
        return
    path = np.array(tracker.path)
    full = len(tracker.path) == tracker.path.maxlen
    off = travel_axis_offset(
        path,
        float(tracker.ipf.estimate[3]),
        cfg.travel_min_m if full else 0.5 * cfg.travel_min_m,
        backward=cfg.walk_backward,
    )
    if off is None:
        return
    if abs(off) > cfg.heading_snap_deg:
        frame.shift[3] += off
    elif full:
        frame.shift[3] += cfg.heading_pull * off


def ipf(tracker: SequenceTracker, frame: FrameState) -> None:
    """The paper's iteration: select the M heaviest distinct, I-grid on L + noise on R, weigh."""
    Q = tracker.ipf.predict(
        frame.shift, damp_axis=frame.unseen, damp=tracker.config.depth_noise_scale
    )
    tracker.ipf.update(Q, tracker.weigh(frame.obs, Q))


def _merge(tracker: SequenceTracker, frame: FrameState, Q: NDArray[np.float64]) -> None:
    tracker.ipf.update(Q, tracker.weigh(frame.obs, Q), merge=True)


def leg_search_stage(tracker: SequenceTracker, frame: FrameState) -> None:
    """Either leg set to each pose of a coarse grid: a leg stuck on the wrong image leg can jump.

    Where several cameras see the person, a searched pose must beat the filter's by
    ``leg_search_margin_several``: one camera seeing the person cut at its side and the other
    nearly end-on hardly tell where a leg is, and the search then jumps it on a likelihood's
    noise. Where one camera sees alone it searches as a lone camera does.
    """
    Q = leg_search(tracker.model, tracker.ipf.estimate)
    W = tracker.weigh(frame.obs, Q)
    if sum(1 for mask in frame.masks if mask.any()) > 1:
        W = W * (1.0 - tracker.config.leg_search_margin_several)
    tracker.ipf.update(Q, W, merge=True)


def legs_swap(tracker: SequenceTracker, frame: FrameState) -> None:
    """The estimate with its legs exchanged: a model half a cycle out of phase comes back."""
    _merge(tracker, frame, legs_exchanged(tracker.model, tracker.ipf.estimate))


def ankle_search_stage(tracker: SequenceTracker, frame: FrameState) -> None:
    """Either ankle's flexion set to each value of a grid: white noise alone lags the push-off."""
    _merge(tracker, frame, ankle_search(tracker.model, tracker.ipf.estimate))


def refine(tracker: SequenceTracker, frame: FrameState) -> None:
    """A finer grid over the heaviest few particles, without the posture prior."""
    cfg = tracker.config
    Q = tracker.ipf.predict(
        noise_scale=cfg.refine_noise_scale,
        M=cfg.refine_M,
        interval_factor=cfg.refine_interval_factor,
        prior=False,
    )
    _merge(tracker, frame, Q)


def build(tracker: SequenceTracker, frame: FrameState) -> None:
    """Choose the person's girth from the silhouettes' area, once, early in the stretch."""
    tracker.observe_build(frame.obs)


STAGES: dict[str, Stage] = {
    "recentre": recentre,
    "depth_cue": depth_cue,
    "heading": heading,
    "ipf": ipf,
    "leg_search": leg_search_stage,
    "legs_swap": legs_swap,
    "ankle_search": ankle_search_stage,
    "refine": refine,
    "build": build,
}
