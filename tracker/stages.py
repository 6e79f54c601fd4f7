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


Stage = Callable[["SequenceTracker", FrameState], None]
HEAD = JOINT_INDEX["head"]
TRUNK_LEAN = [DOF_INDEX[n] for n in ("pelvis_tilt", "trunk_flexion", "neck_flexion")]


def recentre(tracker: SequenceTracker, frame: FrameState) -> None:
    """Move the root by the silhouettes' sideways motion since the last frame (a measurement)."""
    if tracker.previous_columns is None:
        return
    root = tracker.ipf.estimate[:3]
    lateral, frame.unseen = lateral_shift(
        tracker.cameras, tracker.previous_columns, frame.columns, root
    )
    frame.shift[:2] += lateral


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
    frame one camera sees alone takes its cue as it is.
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
        cues = []
        if "floor" in cfg.depth_cues:
            cues.append(float(np.dot(frame.origin - root[:2], axis)))
        if "height" in cfg.depth_cues:
            d = apparent_height_depth(cam, mask, root, height, near)
            if d is not None:
                cues.append(d)
        if not cues:
            continue
        here = float(np.dot(root[:2], axis))
        seen = tracker.depth_seen.setdefault(k, deque(maxlen=cfg.depth_cue_frames if lone else 1))
        seen.append(here + float(np.mean(cues)))
        move = float(np.median(seen)) - here
        moves.append(move * axis)
    if moves:
        step = cfg.depth_gain * np.mean(moves, axis=0)
        length = float(np.hypot(step[0], step[1]))
        if lone and length > cfg.depth_step_max_m and not _cue_agrees(tracker, cfg):
            step *= cfg.depth_step_max_m / length
        frame.shift[:2] += step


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
    """Either leg set to each pose of a coarse grid: a leg stuck on the wrong image leg can jump."""
    _merge(tracker, frame, leg_search(tracker.model, tracker.ipf.estimate))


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
