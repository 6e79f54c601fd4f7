"""A rig of several cameras measures lengths and speeds where more than one saw the walker."""

from __future__ import annotations

import numpy as np
import pytest
from walker import synthetic_walk

from gaitwatch.tracker.gait import analyze_gait
from gaitwatch.tracker.gait.analysis import one_camera_rows

TWO_CAMERAS = np.array([[0.0, -4.0, 1.5], [6.0, -4.0, 1.5]])
#: One camera 6 m from the walked line, facing its middle: the whole walk seen across.
SIDE_CAMERA = np.array([[5.75, -8.0, 1.5]])


def _lagging_ends(fps: float, lone_s: float, shrink: float):
    """A walk whose first and last ``lone_s`` seconds one camera saw alone, its advance
    there ``shrink`` short (one camera's depth lags a walker along its ray), and the
    cameras' count per frame."""
    w = synthetic_walk(duration_s=8.0, fps=fps, heading_deg=0.0)
    T = next(iter(w.points.values())).shape[0]
    n = int(lone_s * fps)
    x = w.points["sacrum"][:, 0]
    lag = np.zeros(T)
    lag[:n] = shrink * (x[n] - x[:n])  # ahead of the truth before the both-see stretch...
    lag[T - n :] = -shrink * (x[T - n :] - x[T - n - 1])  # ...and behind it after
    pts = {k: p + np.stack([lag, 0 * lag, 0 * lag], axis=1) for k, p in w.points.items()}
    views = np.full(T, 2.0)
    views[:n] = views[T - n :] = 1.0
    return w, pts, views


def test_lengths_and_speed_come_from_the_strides_both_cameras_saw() -> None:
    w, pts, views = _lagging_ends(50.0, 2.0, 0.15)
    alone = analyze_gait(pts, w.fps, camera_centers=TWO_CAMERAS).parameters
    both = analyze_gait(pts, w.fps, camera_centers=TWO_CAMERAS, views=views)
    # every stride counted: the lagging ends read the walk several per cent slow
    assert alone["speed_mps"] < 0.97 * w.speed
    assert both.parameters["speed_mps"] == pytest.approx(w.speed, rel=0.01)
    assert both.parameters["stride_length_m"] == pytest.approx(2 * 0.65, rel=0.01)
    assert both.parameters["step_length_m"] == pytest.approx(0.65, rel=0.01)
    # the steps are still counted and timed; only their lengths are left out
    assert both.parameters["steps"] == alone["steps"]
    assert both.parameters["cadence_spm"] == pytest.approx(alone["cadence_spm"], abs=0.5)
    assert any("one camera alone saw" in n for n in both.notes)
    assert any(s["speed_mps"] is None for s in both.strides)


def test_one_camera_all_along_keeps_every_length() -> None:
    w, pts, views = _lagging_ends(50.0, 2.0, 0.15)
    lone = analyze_gait(pts, w.fps, camera_centers=SIDE_CAMERA, views=np.ones_like(views))
    assert all(s["speed_mps"] is not None for s in lone.strides)
    assert one_camera_rows(lone.strides, np.ones_like(views), w.fps) == []


def test_rows_seen_by_one_camera_in_any_frame_are_found() -> None:
    # at 10 fps: frame 5 seen by one camera; a row spans its heel strikes and the landing
    # footprint's 0.2 s after
    views = np.array([2, 2, 2, 2, 2, 1, 2, 2, 2, 2, 2, 2], dtype=float)
    rows = [{"start_s": 0.0, "end_s": 0.2}, {"start_s": 0.2, "end_s": 0.4},
            {"start_s": 0.6, "end_s": 0.8}]  # fmt: skip
    assert one_camera_rows(rows, views, fps=10.0) == [1]
    assert one_camera_rows(rows, np.ones(12), fps=10.0) == []  # one camera all along
