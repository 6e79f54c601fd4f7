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
