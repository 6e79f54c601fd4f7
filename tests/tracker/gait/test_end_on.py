"""One camera: strides walked toward or away from it have no length or speed (`gait.end_on`)."""

from __future__ import annotations

import numpy as np
import pytest
from walker import synthetic_walk

from gaitwatch.tracker.gait import analyze_gait
from gaitwatch.tracker.gait.end_on import END_ON_DEG, end_on_rows, walk_to_ray_deg

# the synthetic walk goes along x from (1, -2) to about (10.5, -2)
ACROSS = np.array([[5.75, -8.0, 1.5]])  # 6 m to the side of the walk's middle
AHEAD = np.array([[14.0, -2.0, 1.5]])  # on the walked line, the walker coming toward it
NEAR_START = np.array([[1.0, -5.0, 1.5]])  # across at the start, end-on at the far end


def test_a_walk_across_the_view_keeps_its_lengths_and_speed() -> None:
    w = synthetic_walk(duration_s=8.0, fps=50.0, heading_deg=0.0)
    g = analyze_gait(w.points, w.fps, camera_centers=ACROSS)
    assert g.parameters["speed_mps"] == pytest.approx(w.speed, rel=0.02)
    assert all(s["speed_mps"] is not None for s in g.strides)
    assert not any("line of sight" in n for n in g.notes)


def test_a_walk_toward_the_camera_gives_its_cadence_but_no_lengths() -> None:
    w = synthetic_walk(duration_s=8.0, fps=50.0, heading_deg=0.0)
    across = analyze_gait(w.points, w.fps, camera_centers=ACROSS).parameters
    g = analyze_gait(w.points, w.fps, camera_centers=AHEAD)
    p = g.parameters
    for key in ("speed_mps", "step_length_m", "stride_length_m", "distance_m"):
        assert p[key] is None and g.null_reasons[key] == "seen_end_on", key
    assert p["cadence_spm"] == pytest.approx(across["cadence_spm"], abs=0.5)
    assert p["steps"] == across["steps"] and p["stride_time_s"] is not None
    assert g.verdict["measurable"]
    assert any(f"within {END_ON_DEG:.0f} degrees" in n for n in g.notes)


def test_only_the_strides_seen_end_on_lose_their_lengths() -> None:
    w = synthetic_walk(duration_s=8.0, fps=50.0, heading_deg=0.0)
    g = analyze_gait(w.points, w.fps, camera_centers=NEAR_START)
    speeds = [s["speed_mps"] for s in g.strides]
    assert speeds[0] is not None and speeds[-1] is None  # across first, end-on at the far end
    assert g.parameters["speed_mps"] == pytest.approx(w.speed, rel=0.02)
    assert g.parameters["distance_m"] is not None


def test_several_cameras_are_left_to_their_own_rule() -> None:
    w = synthetic_walk(duration_s=8.0, fps=50.0, heading_deg=0.0)
    two = np.concatenate([AHEAD, ACROSS])
    g = analyze_gait(w.points, w.fps, camera_centers=two)
    assert all(s["speed_mps"] is not None for s in g.strides)


def test_the_angle_is_read_from_the_path_walked() -> None:
    sacrum = np.stack([np.linspace(0.0, 3.0, 61), np.zeros(61), np.full(61, 0.95)], axis=1)
    fps = 20.0
    assert walk_to_ray_deg(sacrum, np.array([1.5, -4.0, 1.5]), 30.0, fps) == pytest.approx(
        90.0, abs=0.5
    )
    assert walk_to_ray_deg(sacrum, np.array([8.0, 0.0, 1.5]), 30.0, fps) == pytest.approx(
        0.0, abs=0.5
    )
    standing = sacrum.copy()
    standing[:, 0] = 1.0
    assert walk_to_ray_deg(standing, np.array([8.0, 0.0, 1.5]), 30.0, fps) is None
    rows = [{"start_s": 1.0, "end_s": 2.0}]
    assert end_on_rows(rows, sacrum, np.array([8.0, 0.0, 1.5]), fps) == [0]
    assert end_on_rows(rows, sacrum, np.array([1.5, -4.0, 1.5]), fps) == []
