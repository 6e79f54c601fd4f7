"""Cadence from the feet's crossings: sub-frame zero crossings, odd end steps, a limp."""

from __future__ import annotations

import numpy as np
import pytest
from walker import synthetic_walk

from gaitwatch.tracker.gait import analyze_gait
from gaitwatch.tracker.gait.bouts import Bout
from gaitwatch.tracker.gait.cadence import crossing_cadence, trim_end_intervals, zero_crossings


def test_zero_crossings_are_timed_between_frames() -> None:
    fps, period = 20.0, 1.13  # s per cycle: crossings every 0.565 s, off the frame grid
    t = np.arange(0.0, 4.0, 1.0 / fps)
    got = zero_crossings(np.sin(2 * np.pi * (t - 0.3) / period), 5.0) / fps
    want = 0.3 + 0.5 * period * np.arange(7)
    want = want[(want > 0.0) & (want < t[-1])]
    np.testing.assert_allclose(got, want, atol=0.004)
    # jitter around one crossing is one crossing; a NaN gap is not crossed
    assert zero_crossings(np.array([1.0, -0.1, 0.1, -0.2, -1.0, -2.0]), 3.0).size == 1
    assert zero_crossings(np.array([1.0, np.nan, -1.0, -2.0]), 1.0).size == 0


@pytest.mark.parametrize("cadence", [80.0, 110.0, 135.0])
def test_crossing_cadence_of_an_analytic_walk(cadence: float) -> None:
    w = synthetic_walk(cadence_spm=cadence, fps=20.0, duration_s=4.0, heading_deg=0.0)
    bout = Bout(0, len(w.points["l_ankle"]), np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    got, steps = crossing_cadence(w.points["l_ankle"], w.points["r_ankle"], [bout], w.fps)
    assert got == pytest.approx(cadence, rel=0.01)
    assert steps >= int(4.0 * cadence / 60.0) - 2


def test_only_the_frames_several_cameras_saw_time_the_crossings() -> None:
    fps, step = 20.0, 60.0 / 110.0 * 20.0  # 110 steps/min: a crossing every 10.9 frames
    t = np.arange(120.0)
    ahead = np.sin(np.pi * (t - 6.7) / step)
    # one camera alone over the first 12 frames read the feet 2.5 frames early: a first
    # interval 23 % long, which the end trim keeps (Parkinson's walk, two views, seed 8)
    ahead[:12] = np.sin(np.pi * (t[:12] + 2.5 - 6.7) / step)
    l_foot = np.stack([ahead, np.zeros(120), np.zeros(120)], axis=1)
    r_foot = np.zeros((120, 3))
    bout = Bout(0, 120, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    seen = np.ones(120, bool)
    seen[:12] = False
    seen[60:66] = False  # a lone stretch inside the bout adds no step
    skewed, _ = crossing_cadence(l_foot, r_foot, [bout], fps)
    got, steps = crossing_cadence(l_foot, r_foot, [bout], fps, seen=seen)
    assert skewed == pytest.approx(107.5, abs=0.5)
    assert got == pytest.approx(110.0, abs=0.1)
    assert steps >= 7


def test_an_odd_end_interval_is_dropped_and_a_limp_is_kept() -> None:
    steady = 0.65 * np.arange(6) + 0.95
    t = np.r_[0.0, steady]  # the track began with the feet together: a 0.95 s "step"
    np.testing.assert_allclose(trim_end_intervals(t), steady)
    limp = np.cumsum([0.0, 0.55, 0.75, 0.55, 0.75, 0.55, 0.75])  # long and short steps
    np.testing.assert_allclose(trim_end_intervals(limp), limp)
    short = np.array([0.0, 0.9, 1.5, 2.1])  # too few intervals to judge: kept
    np.testing.assert_allclose(trim_end_intervals(short), short)


def test_episode_cadence_is_rounded_like_the_other_parameters() -> None:
    w = synthetic_walk(cadence_spm=107.3, fps=20.0, duration_s=4.0)
    cadence = analyze_gait(w.points, w.fps).parameters["cadence_spm"]
    assert cadence == round(cadence, 4) and cadence == pytest.approx(107.3, rel=0.01)
