"""Gait extraction on walks with a real tracker's faults: depth wobble and jumps, unreliable legs.

Issue 16: one camera's depth wobbles along its viewing ray (Sports2D, +-0.3 m
at 10 m) or jumps (sarwesh's ends), and a side view's leg labels come out
R, L, L, L. These trajectories are built here with the same character.
"""

from __future__ import annotations

import numpy as np
import pytest
from walker import synthetic_walk

from gaitwatch.tracker.gait import analyze_gait
from gaitwatch.tracker.gait.alternation import alternating_feet, violates_alternation
from gaitwatch.tracker.gait.bouts import Bout, find_bouts
from gaitwatch.tracker.gait.events import HEEL_STRIKE, envelope_events
from gaitwatch.tracker.gait.reasons import DETAILS

CAMERA = np.array([[2.0, -10.0, 1.0]])  # 10 m from a walk along +x at y ~ -2


def _wobbled(points: dict, fps: float, amp: float, hz: float, rng: np.random.Generator) -> dict:
    """Every point moved together along y (the camera's ray): a slow wobble plus jitter."""
    T = next(iter(points.values())).shape[0]
    t = np.arange(T) / fps
    dy = amp * np.sin(2 * np.pi * hz * t + 0.7) + rng.normal(0.0, 0.05, T)
    return {k: v + np.outer(dy, [0.0, 1.0, 0.0]) for k, v in points.items()}


def _quarter_turn_path(fps: float) -> np.ndarray:
    """Sacrum: 3 m along +x, a 90-degree left turn of radius 0.6 m, 3 m along +y, at 1.2 m/s."""
    v, r = 1.2, 0.6
    arc = 0.5 * np.pi * r
    s = v * np.arange(int((6.0 + arc) / v * fps)) / fps
    xy = np.empty((s.size, 2))
    a, b = s <= 3.0, (s > 3.0) & (s <= 3.0 + arc)
    c = s > 3.0 + arc
    xy[a] = np.stack([s[a], np.zeros(a.sum())], axis=1)
    phi = (s[b] - 3.0) / r
    xy[b] = np.stack([3.0 + r * np.sin(phi), r - r * np.cos(phi)], axis=1)
    xy[c] = np.stack([np.full(c.sum(), 3.0 + r), r + s[c] - 3.0 - arc], axis=1)
    return np.column_stack([xy + [0.0, -2.0], np.full(s.size, 0.95)])


@pytest.mark.parametrize("cameras", [CAMERA, None])
def test_true_quarter_turn_is_turning(cameras) -> None:
    fps = 30.0
    sac = _quarter_turn_path(fps)
    rng = np.random.default_rng(5)
    sac[:, 1] += rng.normal(0.0, 0.05, len(sac))  # the same depth jitter
    bouts, turning = find_bouts(sac, fps, treadmill=False, camera_centers=cameras)
    assert turning.any()
    t_turn = np.flatnonzero(turning) / fps
    # The arc runs from 2.5 s to 3.3 s; the low-pass spreads it by under a second.
    assert t_turn.min() > 1.5 and t_turn.max() < 4.5
    assert len(bouts) == 2
    assert abs(float(bouts[0].forward @ bouts[1].forward)) < 0.2  # perpendicular


def test_depth_jumps_at_the_ends_are_neither_turning_nor_distance() -> None:
    w = synthetic_walk(fps=60.0, duration_s=4.0, heading_deg=0.0)
    pts = {k: v.copy() for k, v in w.points.items()}
    T = next(iter(pts.values())).shape[0]
    ramp = np.zeros(T)
    ramp[:10] = np.linspace(1.9, 0.0, 10)  # sarwesh: 1.9 m along the ray in 9 frames
    ramp[-14:] = np.linspace(0.0, 1.7, 14)
    pts = {k: v + np.outer(ramp, [0.0, 1.0, 0.0]) for k, v in pts.items()}
    r = analyze_gait(pts, w.fps, relabel_crossings=False)
    assert r.depth_jump_frames >= 20
    assert not any("turning" in n for n in r.notes), r.notes
    assert len(r.bouts) == 1
    assert r.parameters["distance_m"] == pytest.approx(w.speed * 4.0, rel=0.1)


def test_issue_labels_alternate() -> None:
    frames = [20.5, 54.0, 83.5, 117.6]  # the heel strikes of issue 16, labelled R, L, L, L
    feet = ["right", "left", "left", "left"]
    assert violates_alternation(frames, feet)
    out = alternating_feet(frames, feet)
    assert all(a != b for a, b in zip(out, out[1:], strict=False))
    assert not violates_alternation(frames, out)
    # A missed heel strike (an interval of two steps) lands the same foot twice, rightly.
    assert alternating_feet([0.0, 33.0, 99.0], ["left", "right", "right"]) == [
        "left", "right", "right"
    ]  # fmt: skip


def _position_labelled(points: dict) -> dict:
    """A tracker that calls the foot in front 'left': labels wrong every other step."""
    out = {k: v.copy() for k, v in points.items()}
    front_r = out["r_ankle"][:, 0] > out["l_ankle"][:, 0]
    for part in ("knee", "ankle", "heel", "toe"):
        lv, rv = out[f"l_{part}"], out[f"r_{part}"]
        lv[front_r], rv[front_r] = points[f"r_{part}"][front_r], points[f"l_{part}"][front_r]
    return out


def test_four_heel_strikes_with_noisy_labels_give_three_steps() -> None:
    # sarwesh's character: 60 fps, 2.26 s, four heel strikes in view, labels by position.
    w = synthetic_walk(fps=60.0, duration_s=2.26, heading_deg=0.0, cadence_spm=107.0)
    pts = _position_labelled(w.points)
    true_hs = np.sort(np.concatenate(list(w.heel_strikes.values())))
    true_hs = true_hs[(true_hs > 0.15) & (true_hs < 2.1)]
    r = analyze_gait(pts, w.fps, relabel_crossings=False)
    hs = [e for e in r.events if e["type"] == HEEL_STRIKE]
    feet = [e["foot"] for e in hs]
    assert all(a != b for a, b in zip(feet, feet[1:], strict=False)), feet
    assert r.parameters["steps"] >= len(true_hs) - 1
    assert r.parameters["cadence_spm"] == pytest.approx(107.0, abs=3.0)
    assert r.verdict == {"measurable": True, "reason": None, "detail": "gait measured"}


def test_envelope_events_ignore_the_labels() -> None:
    w = synthetic_walk(fps=60.0, duration_s=3.0, heading_deg=0.0)
    pts = _position_labelled(w.points)
    T = pts["sacrum"].shape[0]
    bout = Bout(0, T, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
    heel = {"left": pts["l_heel"], "right": pts["r_heel"]}
    toe = {"left": pts["l_toe"], "right": pts["r_toe"]}
    ev = envelope_events(heel, toe, pts["sacrum"], bout, 0, w.fps)
    hs = [e for e in ev if e.kind == HEEL_STRIKE]
    true_hs = np.sort(np.concatenate(list(w.heel_strikes.values())))
    assert len(hs) >= 4
    for e in hs:
        assert np.min(np.abs(true_hs - e.t)) < 0.04
    assert all(a.foot != b.foot for a, b in zip(hs, hs[1:], strict=False))


def test_every_null_parameter_says_why() -> None:
    w = synthetic_walk(fps=30.0, duration_s=1.2, heading_deg=0.0)
    r = analyze_gait(w.points, w.fps)
    nulls = {k for k, v in r.parameters.items() if v is None}
    assert nulls and set(r.null_reasons) == nulls
    assert set(r.null_reasons.values()) <= set(DETAILS)
    assert r.null_reasons["stride_time_cv_pct"] == "too_few_strides"
    d = r.to_dict()
    assert d["null_reasons"] == r.null_reasons and "measurable" in d["verdict"]
    # Standing still: nothing walks.
    still = {k: np.repeat(v[:1], 60, axis=0) for k, v in w.points.items()}
    s = analyze_gait(still, 30.0)
    assert s.verdict["measurable"] is False and s.verdict["reason"] == "not_walking"
    assert s.null_reasons["cadence_spm"] == "not_walking"
    # A lost model tracking at weight ~0 gives nothing, and says so.
    long = synthetic_walk(fps=30.0, duration_s=6.0, heading_deg=0.0)
    T = long.points["sacrum"].shape[0]
    lost = analyze_gait(long.points, 30.0, weights=np.full(T, 0.02))
    assert lost.parameters["cadence_spm"] is None and lost.parameters["steps"] is None
    assert lost.verdict["reason"] == "poor_tracking"
    assert lost.null_reasons["speed_mps"] == "poor_tracking"
    # A treadmill without its belt speed has timing but no scale.
    tm = analyze_gait(synthetic_walk(treadmill=True, fps=30.0).points, 30.0)
    assert tm.null_reasons["speed_mps"] == "no_scale" and tm.verdict["measurable"] is True


def test_bouts_of_a_track_read_a_lone_cameras_depth_wobble_with_its_centre() -> None:
    """The door's `measure_bouts` hands the cameras' centres to the gait: a side walk whose
    depth wobbles like Sports2D's (+-0.3 m at 0.5 Hz, 10 m away) keeps its cadence and
    speed (measured: 105.0 spm, 1.128 m/s, 0.8 s read as turning); read without the centre
    the wobble is 4.3 s of turns and nothing is measured."""
    from gaitwatch.tracker.tracker import measure_bouts

    fps = 30.0
    walk = synthetic_walk(fps=fps, duration_s=6.0, heading_deg=0.0, cadence_spm=105.0)
    pts = {k: v + [0.0, -2.0, 0.0] for k, v in walk.points.items()}
    pts = _wobbled(pts, fps, 0.3, 0.5, np.random.default_rng(3))
    T = next(iter(pts.values())).shape[0]
    (bout,) = measure_bouts(pts, np.ones(T), fps, CAMERA)
    gait = bout.gait
    assert gait.parameters["cadence_spm"] == pytest.approx(105.0, abs=2.0)
    assert gait.parameters["speed_mps"] == pytest.approx(walk.speed, rel=0.03)
    assert sum(b["end_frame"] - b["start_frame"] + 1 for b in gait.bouts) > 0.8 * T
    (blind,) = measure_bouts(pts, np.ones(T), fps)
    assert blind.gait.parameters["cadence_spm"] is None


def test_heel_strikes_labelled_by_timing_step_from_the_landing_heel() -> None:
    """Sports2D through the daemon: the tracker's legs were exchanged for two steps, its
    heel strikes labelled R, L, L, L, R, 18 frames apart at 30 fps (2 steps, 48.6 steps/min).
    `alternate_labels` rebuilds the feet from the timing, and in a relabelled bout each
    footprint is the heel in front as it lands (the tracker's heel of that name may be
    the one behind): every step keeps its length."""
    from gaitwatch.tracker.gait.bouts import Bout
    from gaitwatch.tracker.gait.events import TOE_OFF, Event, alternate_labels
    from gaitwatch.tracker.gait.parameters import build_rows

    w = synthetic_walk(fps=30.0, duration_s=6.0, heading_deg=0.0, cadence_spm=98.0)
    fps, T = w.fps, len(w.points["sacrum"])
    true = sorted((t, f) for f, ts in w.heel_strikes.items() for t in ts if 0.5 < t < 5.5)
    said = [f for _, f in true]
    said[2], said[3] = said[3], said[2]  # the exchanged legs: ... R, L, L, L, R ...
    events = [Event(t, t * fps, f, HEEL_STRIKE, 0) for (t, _), f in zip(true, said, strict=True)]
    events.append(Event(true[0][0] + 0.1, (true[0][0] + 0.1) * fps, "left", TOE_OFF, 0))
    fixed = alternate_labels(events)
    feet = [e.foot for e in fixed if e.kind == HEEL_STRIKE]
    assert all(a != b for a, b in zip(feet, feet[1:], strict=False)), feet
    # the tracker's heels, exchanged around those two heel strikes
    heel = {"left": w.points["l_heel"].copy(), "right": w.points["r_heel"].copy()}
    t = np.arange(T) / fps
    swap = (t > true[2][0] - 0.2) & (t < true[4][0] - 0.2)
    heel["left"][swap], heel["right"][swap] = w.points["r_heel"][swap], w.points["l_heel"][swap]
    legs = {
        f: {j: w.points[f"{f[0]}_{j}"] for j in ("hip", "knee", "ankle")} for f in heel
    }  # fmt: skip
    bout = [Bout(0, T, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))]
    steps, _ = build_rows(fixed, bout, heel, w.points["sacrum"], legs, fps, treadmill=False,
                          belt_speed_mps=None, relabelled=[0])  # fmt: skip
    lengths = [s["length_m"] for s in steps]
    assert len(lengths) == len(true) - 1
    assert np.allclose(lengths, 0.65, atol=0.05), lengths
