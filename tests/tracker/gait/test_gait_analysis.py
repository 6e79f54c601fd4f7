"""analyze_gait on analytic walks: exact cadence, lengths, widths; turn, treadmill, noise, swaps."""

from __future__ import annotations

import json

import numpy as np
import pytest
from walker import swap_legs, synthetic_walk

from gaitwatch.tracker.gait import PARAMETER_KEYS, analyze_gait
from gaitwatch.tracker.gait.legs import crossing_swaps

SPEC_KEYS = (
    "speed_mps cadence_spm step_length_m step_length_l_m step_length_r_m stride_length_m "
    "step_width_m stride_time_s stride_time_cv_pct stance_pct swing_pct double_support_pct "
    "knee_rom_l_deg knee_rom_r_deg hip_rom_l_deg hip_rom_r_deg step_asymmetry_pct steps strides "
    "duration_s distance_m quality"
).split()


def test_keys_are_exactly_the_spec_section_5() -> None:
    assert list(PARAMETER_KEYS) == SPEC_KEYS
    w = synthetic_walk(duration_s=4.0, fps=50.0)
    result = analyze_gait(w.points, w.fps)
    assert list(result.parameters) == SPEC_KEYS
    d = json.loads(json.dumps(result.to_dict()))
    assert set(d) >= {"parameters", "steps", "strides", "events", "bouts"}


@pytest.mark.parametrize(
    ("fps", "cadence", "step", "width"),
    [(100.0, 110.0, 0.65, 0.12), (20.0, 110.0, 0.65, 0.12), (30.0, 95.0, 0.50, 0.15),
     (25.0, 80.0, 0.40, 0.18)],
)  # fmt: skip
def test_analytic_walk_is_measured_exactly(fps: float, cadence: float, step: float, width: float):
    w = synthetic_walk(cadence_spm=cadence, step_length_m=step, step_width_m=width, fps=fps)
    p = analyze_gait(w.points, w.fps).parameters
    assert p["cadence_spm"] == pytest.approx(cadence, abs=0.3)
    assert p["step_length_m"] == pytest.approx(step, abs=0.003)
    assert p["step_length_l_m"] == pytest.approx(step, abs=0.003)
    assert p["step_length_r_m"] == pytest.approx(step, abs=0.003)
    assert p["stride_length_m"] == pytest.approx(2 * step, abs=0.005)
    assert p["step_width_m"] == pytest.approx(width, abs=0.002)
    assert p["stride_time_s"] == pytest.approx(120.0 / cadence, rel=0.005)
    assert p["speed_mps"] == pytest.approx(w.speed, rel=0.005)
    assert p["stride_time_cv_pct"] < 1.0
    assert p["step_asymmetry_pct"] < 0.5
    # Phases carry the event detector's bias (a few frames): truth is 62 % / 24 %.
    assert p["stance_pct"] == pytest.approx(62.0, abs=2.5)
    assert p["swing_pct"] == pytest.approx(100 - p["stance_pct"], abs=1e-6)
    assert p["double_support_pct"] == pytest.approx(24.0, abs=4.0)
    # Every heel strike but those at the very ends gives a step.
    n_hs = sum(len(v) for v in w.heel_strikes.values())
    assert n_hs - 3 <= p["steps"] <= n_hs - 1
    assert p["strides"] >= p["steps"] - 2
    assert p["quality"] > 0.9
    assert p["duration_s"] == pytest.approx(8.0, abs=0.05)
    assert p["distance_m"] == pytest.approx(w.speed * 8.0, rel=0.05)


def test_events_match_the_analytic_heel_strikes() -> None:
    w = synthetic_walk(fps=100.0)
    r = analyze_gait(w.points, w.fps)
    for foot in ("left", "right"):
        mine = np.array(
            [e["t"] for e in r.events if e["foot"] == foot and e["type"] == "heel_strike"]
        )
        truth = w.heel_strikes[foot]
        err = np.array([np.min(np.abs(truth - t)) for t in mine])
        assert np.all(err < 0.03), err


def test_treadmill_gives_timing_but_no_lengths_without_belt_speed() -> None:
    w = synthetic_walk(treadmill=True, fps=60.0)
    r = analyze_gait(w.points, w.fps)
    p = r.parameters
    assert r.treadmill
    assert p["cadence_spm"] == pytest.approx(110.0, abs=0.3)
    assert p["stride_time_s"] == pytest.approx(120 / 110, rel=0.005)
    assert p["double_support_pct"] == pytest.approx(24.0, abs=4.0)
    for k in ("speed_mps", "step_length_m", "stride_length_m", "distance_m", "step_asymmetry_pct"):
        assert p[k] is None, k
    assert any("belt_speed_mps" in n for n in r.notes)
    assert p["step_width_m"] == pytest.approx(0.12, abs=0.002)
    belt = analyze_gait(w.points, w.fps, belt_speed_mps=1.1917).parameters
    assert belt["speed_mps"] == pytest.approx(1.1917)
    assert belt["stride_length_m"] == pytest.approx(1.1917 * belt["stride_time_s"], rel=1e-3)
    assert belt["step_length_m"] == pytest.approx(0.65, rel=0.01)


def test_turn_is_cut_out() -> None:
    w = synthetic_walk(turn_at_m=3.0, duration_s=10.0, fps=30.0)
    r = analyze_gait(w.points, w.fps)
    p = r.parameters
    assert len(r.bouts) == 2
    assert w.turn is not None
    t0, t1 = w.turn
    for s in r.steps:  # no step of the turn is measured
        assert s["end_s"] < t0 or s["start_s"] > t1, s
    assert p["step_length_m"] == pytest.approx(0.65, abs=0.003)
    assert p["step_width_m"] == pytest.approx(0.12, abs=0.003)
    assert p["cadence_spm"] == pytest.approx(110.0, abs=1.0)
    assert p["speed_mps"] == pytest.approx(w.speed, rel=0.01)
    # The two bouts walk in opposite directions.
    d0, d1 = (np.array(b["direction"]) for b in r.bouts)
    assert d0 @ d1 < -0.95
    assert any("turning" in n for n in r.notes)


def _means(p: dict) -> dict:
    return {k: p[k] for k in ("cadence_spm", "step_length_m", "stride_length_m", "speed_mps",
                              "stride_time_s", "step_width_m")}  # fmt: skip


@pytest.mark.parametrize("fps", [20.0, 50.0])
def test_noise_and_leg_swaps_change_neither_counts_nor_means(fps: float) -> None:
    rng = np.random.default_rng(7)
    w = synthetic_walk(fps=fps, duration_s=10.0)
    clean = analyze_gait(w.points, w.fps)
    T = len(w.points["sacrum"])
    # The tracker's mistakes: legs swapped for 2-6 frames, 6 times; 1 cm noise on every point.
    frames = np.zeros(T, dtype=bool)
    for start in rng.choice(np.arange(5, T - 10), size=6, replace=False):
        frames[start : start + rng.integers(2, 7)] = True
    bad = swap_legs(w.points, frames)
    bad = {k: v + rng.normal(0.0, 0.01, v.shape) for k, v in bad.items()}
    noisy = analyze_gait(bad, w.fps)
    assert noisy.swapped_frames >= 0.8 * frames.sum()
    assert noisy.parameters["steps"] == clean.parameters["steps"]
    assert noisy.parameters["strides"] == clean.parameters["strides"]
    for k, v in _means(clean.parameters).items():
        assert noisy.parameters[k] == pytest.approx(v, rel=0.03), k
    assert noisy.parameters["quality"] < clean.parameters["quality"]


def test_missing_frames_are_bridged_or_split() -> None:
    w = synthetic_walk(fps=30.0, duration_s=10.0)
    pts = {k: v.copy() for k, v in w.points.items()}
    for v in pts.values():
        v[100:104] = np.nan  # 0.13 s: bridged
        v[200:230] = np.nan  # 1 s: the track is lost, two bouts
    r = analyze_gait(pts, w.fps)
    assert len(r.bouts) == 2
    assert r.parameters["step_length_m"] == pytest.approx(0.65, abs=0.005)
    assert r.parameters["quality"] < 0.95


def test_too_short_or_empty_episodes_give_nulls_not_guesses() -> None:
    w = synthetic_walk(fps=30.0, duration_s=1.6)
    p = analyze_gait(w.points, w.fps).parameters
    assert p["strides"] <= 1
    assert p["stride_time_cv_pct"] is None
    empty = {k: np.full_like(v, np.nan) for k, v in w.points.items()}
    r = analyze_gait(empty, w.fps)
    assert r.parameters["steps"] == 0 and r.parameters["strides"] == 0
    assert all(
        r.parameters[k] is None for k in SPEC_KEYS if k not in ("steps", "strides", "quality")
    )
    assert r.parameters["quality"] == 0.0
    standing = {k: np.repeat(v[:1], 60, axis=0) for k, v in w.points.items()}
    assert analyze_gait(standing, 30.0).parameters["steps"] == 0


def test_bad_input_is_refused() -> None:
    w = synthetic_walk(fps=30.0, duration_s=2.0)
    with pytest.raises(ValueError, match="fps"):
        analyze_gait(w.points, 0.0)
    with pytest.raises(ValueError, match="shape"):
        analyze_gait({**w.points, "l_knee": np.zeros((3, 3))}, 30.0)


def test_weights_lower_quality() -> None:
    w = synthetic_walk(fps=30.0)
    T = len(w.points["sacrum"])
    hi = analyze_gait(w.points, w.fps, weights=np.full(T, 0.9)).parameters["quality"]
    lo = analyze_gait(w.points, w.fps, weights=np.full(T, 0.3)).parameters["quality"]
    assert 0.0 < lo < hi <= 1.0


def test_side_view_labels_front_foot_always_left() -> None:
    """The worst side-view tracker: its 'left' leg is whichever is in front, every frame."""
    rng = np.random.default_rng(11)
    w = synthetic_walk(fps=20.0, duration_s=10.0, heading_deg=0.0)
    clean = analyze_gait(w.points, w.fps).parameters
    front_r = (w.points["l_ankle"][:, 0] - w.points["r_ankle"][:, 0]) < 0
    bad = swap_legs(w.points, front_r)
    bad = {k: v + rng.normal(0.0, 0.01, v.shape) for k, v in bad.items()}
    # The crossings alone rebuild the labels (up to the frames at a crossing).
    sw, n_cross = crossing_swaps(bad["l_ankle"], bad["r_ankle"], np.array([1.0, 0, 0]), w.fps)
    assert n_cross >= 17
    apart = np.abs(w.points["l_ankle"][:, 0] - w.points["r_ankle"][:, 0]) > 0.1
    agree = (sw == front_r)[apart]
    assert agree.mean() > 0.97 or (~agree).mean() > 0.97  # which foot is 'left' is a vote
    p = analyze_gait(bad, w.fps).parameters
    assert p["steps"] == clean["steps"] and p["strides"] == clean["strides"]
    for k, v in _means(clean).items():
        tol = {"abs": 0.008} if k == "step_width_m" else {"rel": 0.03}  # 1 cm noise on 12 cm
        assert p[k] == pytest.approx(v, **tol), k
    assert p["double_support_pct"] == pytest.approx(clean["double_support_pct"], abs=3.0)


def test_one_long_swap_in_mid_stance() -> None:
    w = synthetic_walk(fps=30.0, duration_s=10.0)
    clean = analyze_gait(w.points, w.fps).parameters
    frames = np.zeros(len(w.points["sacrum"]), dtype=bool)
    frames[100:160] = True  # 2 s: starts and ends wherever the feet are
    p = analyze_gait(swap_legs(w.points, frames), w.fps).parameters
    assert p["steps"] == clean["steps"]
    for k, v in _means(clean).items():
        assert p[k] == pytest.approx(v, rel=0.02), k


def test_consistency_gates() -> None:
    """The checks against the pelvis that withhold a poor track's steps (see the e2e note)."""
    from gaitwatch.tracker.gait.analysis import (
        MAX_STEP_MISMATCH,
        _step_mismatch,
        _stride_consistent,
    )

    # A Parkinson scene tracked badly: 167 steps/min of 0.18 m at 0.665 m/s.
    bad = {"step_length_m": 0.184, "cadence_spm": 167.5, "speed_mps": 0.665}
    assert _step_mismatch(bad) == pytest.approx(0.227, abs=0.005)
    assert _step_mismatch(bad) > MAX_STEP_MISMATCH
    good = {"step_length_m": 0.65, "cadence_spm": 110.0, "speed_mps": 1.1917}
    assert _step_mismatch(good) < 0.001
    assert _step_mismatch({"step_length_m": None, "cadence_spm": 1.0, "speed_mps": 1.0}) is None
    assert _stride_consistent({"length_m": 1.3, "speed_mps": 1.2, "time_s": 1.1})
    assert not _stride_consistent({"length_m": 0.5, "speed_mps": 1.2, "time_s": 1.1})
    assert _stride_consistent({"length_m": None, "speed_mps": None, "time_s": 1.1})
    # Every real walk of ../shared/data/mocap stays within 6 % (tested in test_gait_mocap).
